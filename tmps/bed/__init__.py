"""The bed: abrasion (eqs. 13-14), its meshes and its plots."""
