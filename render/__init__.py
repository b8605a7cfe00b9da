"""Offscreen renderer for tmps output folders (frames, animations, bed views).

Not built yet: see the renderer issue. It will read only what a run wrote
(``particles/*.vtu``, ``bodies/``, ``bed/``), never solver internals.
"""
