"""``render_run``: PNG frames (and MP4s) for each view of a run's output folder."""

from __future__ import annotations

import glob
import os
from pathlib import Path

import numpy as np

from tmps.errors import ConfigError
from tmps.io.atomic import atomic_path

from . import views as views_mod
from .reader import RenderError, RunFolder

BACKENDS = ("auto", "ggui", "splat")


def vulkan_available() -> bool:
    """A Vulkan ICD is installed (checked before GGUI is tried: a missing driver may abort, not raise)."""
    if os.environ.get("VK_ICD_FILENAMES") or os.environ.get("VK_DRIVER_FILES"):
        return True
    dirs = ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d")
    return any(glob.glob(os.path.join(d, "*.json")) for d in dirs)


def make_renderer(backend: str, width: int, height: int, log=print):
    if backend not in BACKENDS:
        raise ConfigError(f"--backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    if backend in ("auto", "ggui"):
        reason = None
        if vulkan_available():
            try:
                from .ggui import GGUIRenderer

                return GGUIRenderer(width, height)
            except Exception as err:  # noqa: BLE001 - any driver failure means: fall back
                reason = f"GGUI failed ({str(err).splitlines()[0][:120]})"
        else:
            reason = "no Vulkan driver found"
        if backend == "ggui":
            raise RenderError(f"--backend ggui: {reason}")
        log(f"tmps render: {reason}: using the Taichi point splatter")
    from .splat import Splatter

    return Splatter(width, height)


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 1280x720") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192) or w % 2 or h % 2:
        raise ConfigError(f"--size {text!r}: width and height must be even, in [16, 8192]")
    return w, h


def _write_png(path: Path, image: np.ndarray) -> None:
    import imageio.v3 as iio

    with atomic_path(path) as tmp:
        iio.imwrite(tmp, image, extension=".png")


def _write_mp4(path: Path, images: list[np.ndarray], fps: int) -> None:
    import imageio.v2 as iio2

    with atomic_path(path, keep_extension=True) as tmp:
        writer = iio2.get_writer(tmp, format="FFMPEG", mode="I", fps=fps, codec="libx264", macro_block_size=1,
                                 pixelformat="yuv420p")
        try:
            for im in images:
                writer.append_data(im)
        finally:
            writer.close()


def render_run(run_dir, views=views_mod.SCENE_VIEWS, every: int = 1, size=(1280, 720), mp4: bool = False,
               backend: str = "auto", fps: int = 10, at: float | None = None, log=print) -> dict:
    """Render every ``every``-th complete frame of ``run_dir`` for each view (with ``at``: only the
    complete frame nearest that time).

    Writes ``frames/VIEW/NNNNNN.png`` (NNNNNN = the particle frame's index)
    and, with ``mp4``, ``frames/VIEW.mp4``. Returns what was written.
    """
    if every < 1:
        raise ConfigError(f"--every {every}: expected a positive integer")
    for v in views:
        if v not in views_mod.VIEWS:
            raise ConfigError(f"--view {v!r}: expected one of {', '.join(views_mod.VIEWS)}, or all")
    run = RunFolder(run_dir)
    if "bed" in views and not (run.root / "bed").is_dir():
        raise RenderError(f"--view bed: {run.root} has no bed/ (the scene has no erodible bed)")
    lo, hi = run.bounds()
    frames = run.frames[::every]
    if at is not None:
        frames = [min(run.frames, key=lambda fr: abs(fr.t - at))]
    wear_top = run.wear_scale()
    renderer = make_renderer(backend, *size, log=log)
    out = {"backend": renderer.name, "frames": {}, "mp4": {}}
    try:
        for vname in views:
            view = views_mod.make(vname, lo, hi, run.spacing)
            images, paths = [], []
            for fr in frames:
                data = fr.read()
                keep = view.select(data)
                rgb = views_mod.colours(data, keep, wear_top)
                x, kind = data["x"][keep], data["kind"][keep]
                if vname == "bed":  # a map: each surface particle at its plan position, all at one height
                    x = np.column_stack([data["bed_x0"][keep][:, :2], np.zeros(len(x))])
                    kind = np.full(len(x), views_mod.BED)
                else:
                    x = view.gravel_in_front(x, kind)
                img = renderer.draw(view, x, kind, rgb)
                img = stamp_frame(img, fr.t, vname, run.meta.get("scene", ""), wear_top)
                path = run.root / "frames" / vname / f"{fr.index:06d}.png"
                _write_png(path, img)
                images.append(img)
                paths.append(path)
            out["frames"][vname] = paths
            if mp4:
                path = run.root / "frames" / f"{vname}.mp4"
                _write_mp4(path, images, fps)
                out["mp4"][vname] = path
    finally:
        renderer.close()
    return out


def stamp_frame(img: np.ndarray, t: float, view: str, scene: str, wear_top: float = 0.0) -> np.ndarray:
    from .compose import stamp

    return stamp(img, f"{scene}  {view}  t = {t:.3f} s", wear_top=wear_top, cmap=views_mod.WEAR_CMAP)
