"""Gravel: shapes and classes, rigid clusters, wall repulsion (eqs. 11-12), saltation books."""
