"""The one place that calls ``ti.init``.

``arch="cpu"`` is ``ti.cpu`` on purpose: ``ti.gpu`` would pick lavapipe's
slow Vulkan on a machine with mesa installed, and Vulkan has no float64.
``arch="cuda"`` is ``ti.cuda``. The offline cache is always on, so a second
run of the same scene starts without recompiling.
"""

from __future__ import annotations

import os

import taichi as ti

from .errors import BackendError

ARCHS = ("cpu", "cuda")
PRECISIONS = ("f32", "f64")

_state: dict = {}


def init(arch: str = "cpu", precision: str = "f64", debug: bool = False, profile: bool = False) -> None:
    """Initialise Taichi once per process; a repeated call must agree with the first.

    ``profile`` turns Taichi's kernel profiler on (``ti.profiler.print_kernel_profiler_info``).
    """
    if arch not in ARCHS:
        raise BackendError(f"--arch {arch!r} is not supported (allowed: {', '.join(ARCHS)})")
    if precision not in PRECISIONS:
        raise BackendError(f"precision {precision!r} is not supported (allowed: {', '.join(PRECISIONS)})")
    if _state:
        if (_state["arch"], _state["precision"]) != (arch, precision):
            raise BackendError(
                f"Taichi already initialised with arch={_state['arch']} precision={_state['precision']}; "
                f"cannot switch to arch={arch} precision={precision} in the same process"
            )
        return
    fp = ti.f64 if precision == "f64" else ti.f32
    kwargs = dict(
        arch=ti.cpu if arch == "cpu" else ti.cuda,
        default_fp=fp,
        default_ip=ti.i32,
        offline_cache=True,
        debug=debug,
        kernel_profiler=profile,
        log_level=ti.WARN,
    )
    if arch == "cpu":
        kwargs["cpu_max_num_threads"] = int(os.environ.get("TMPS_THREADS", os.cpu_count() or 1))
    else:
        kwargs["device_memory_fraction"] = 0.9
    ti.init(**kwargs)
    _state.update(arch=arch, precision=precision, threads=kwargs.get("cpu_max_num_threads", 1))


def ensure(arch: str = "cpu", precision: str = "f32") -> None:
    """Initialise Taichi with these settings unless it already runs (with any): for tools that
    work with either precision, such as the renderer."""
    if not _state:
        init(arch, precision)


def threads() -> int:
    """CPU threads of a parallel loop (1 on CUDA, where Taichi maps loops to GPU threads)."""
    return int(_state.get("threads", 1)) if _state.get("arch") == "cpu" else 1


def is_cpu() -> bool:
    """True on the CPU backend, where tmps adds floating-point sums in a fixed order (bit-identical
    results on any thread count); on CUDA some are atomic sums in the order the hardware picks."""
    return _state.get("arch") == "cpu"


def current() -> dict[str, str]:
    """The arch and precision Taichi runs with; raises if :func:`init` was not called."""
    if not _state:
        raise BackendError("tmps.backend.init() must be called before building a simulation")
    return {k: _state[k] for k in ("arch", "precision")}
