"""The one place that calls ``ti.init``.

``arch="cpu"`` is ``ti.cpu`` on purpose: ``ti.gpu`` would pick lavapipe's
slow Vulkan on a machine with mesa installed, and Vulkan has no float64.
``arch="cuda"`` is ``ti.cuda``. The offline cache is always on, so a second
run of the same scene starts without recompiling.

Outside debug mode, Taichi's front end is told to keep a statement's source position as file, line,
function and that line's text (:func:`_lean_positions`) instead of the caret-marked, re-wrapped excerpt
it builds for every statement of every kernel it translates (the cache or not: the offline cache's key
is taken from the translated kernel). That excerpt is a large share of a cold start (`tmps bench
startup` measures the starts).
"""

from __future__ import annotations

import os

import taichi as ti

from tmps.errors import BackendError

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
    if not debug:
        _lean_positions()
    ti.init(**kwargs)
    _state.update(arch=arch, precision=precision, threads=kwargs.get("cpu_max_num_threads", 1))


def _lean_positions() -> bool:
    """Replace the source excerpt that Taichi 1.7's front end renders for each statement it
    translates (``ASTTransformerContext.get_pos_info``: the statement's lines re-wrapped with a
    caret line under them, for compile errors and debug-mode asserts) by file, line, function and
    the line's text. Returns whether it did (only on the Taichi this package pins, where that
    method is as read)."""
    try:
        from taichi.lang.ast import ast_transformer_utils as utils
    except ImportError:
        return False
    ctx = getattr(utils, "ASTTransformerContext", None)
    if ti.__version__[:2] != (1, 7) or ctx is None or not hasattr(ctx, "get_pos_info"):
        return False

    def position(self, node) -> str:
        line = self.src[node.lineno - 1] if 0 < node.lineno <= len(self.src) else ""
        return f'File "{self.file}", line {node.lineno + self.lineno_offset}, in {self.func.func.__name__}:\n{line}\n'

    ctx.get_pos_info = position
    return True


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
