"""Offscreen renderer for tmps output folders: frames, animations, (bed views to come).

It reads only what a run wrote (``run.json``, ``particles.pvd`` and the VTU
files it lists), never solver internals, so a finished run or one still
being written can be rendered. Two backends draw the same orthographic
views: GGUI (``ti.ui.Window(show_window=False)``, Vulkan; on a CPU machine
Mesa's lavapipe) and, where no Vulkan driver is found, a pure-Taichi point
splatter with a depth buffer.
"""

from .api import render_run  # noqa: F401
