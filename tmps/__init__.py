"""tmps: the 3D MPS solid-liquid two-phase particle method of Ikari, Gotoh & Sakai.

Importing tmps never initialises Taichi: the one caller of ``ti.init`` is
:func:`tmps.backend.init`, called by the CLI (or a test's conftest) before
any simulation is built.
"""

__version__ = "0.1.0"
