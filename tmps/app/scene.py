"""Scene scripts: Python files in ``scenes/`` with a docstring, parameters and presets.

A scene module defines

- a docstring naming its source and expected run time;
- ``Params``: a frozen dataclass of the scene's own parameters (declared
  with :func:`tmps.config.param`, so they are typed and range-checked);
- optionally ``DEFAULTS``: nested overrides of the solver sections every preset shares;
- ``PRESETS``: ``{name: nested overrides}``, at least ``ci`` (the tests run it);
- ``build(cfg) -> Layout``: the initial particles and the domain box;
- optionally ``measure(sim) -> dict``: one row of ``series.csv`` (must contain ``t``; without
  it: t, step and top speed);
- optionally ``summarize(series, cfg, layout) -> dict``: the results for ``run.json`` (without
  it: the top speed);
- optionally ``validate(cfg)``: consistency checks, raising ConfigError;
- optionally ``camera(cfg) -> {"box": [lo, hi]}``: the box the renderer frames;
- optionally ``report(run_dir, series, meta)``: plots and Markdown for report.md;
- optionally ``finish(sim, layout)``: read the finished simulation's state
  (e.g. the gravel's impact record) into ``layout.extra`` for ``summarize``;
- optionally ``SWEEP``: ``{panel title: [summary keys as a.b.c]}``, what ``tmps sweep``
  plots against each swept parameter.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from tmps import config as config_mod
from tmps.errors import ConfigError, SceneNotFound, TmpsError

REPO_SCENES = Path(__file__).resolve().parents[2] / "scenes"  # the repository's scenes/, beside tmps/


def search_dirs() -> list[Path]:
    dirs = [Path.cwd() / "scenes", REPO_SCENES]
    out = []
    for d in dirs:
        if d not in out:
            out.append(d)
    return out


def available() -> list[str]:
    names = set()
    for d in search_dirs():
        if d.is_dir():
            names.update(p.stem for p in d.glob("*.py") if not p.stem.startswith("_"))
    return sorted(names)


def find(name: str) -> Path:
    """A scene by path (``scenes/dam_break.py``) or by name (``dam_break``)."""
    p = Path(name)
    if p.suffix == ".py" and p.is_file():
        return p.resolve()
    for d in search_dirs():
        cand = d / f"{p.stem}.py"
        if cand.is_file():
            return cand.resolve()
    raise SceneNotFound(f"scene {name!r} not found (available: {', '.join(available()) or 'none'})")


@dataclass
class Scene:
    name: str
    path: Path
    module: ModuleType

    @property
    def presets(self) -> dict:
        return self.module.PRESETS

    def config(self, preset: str = "ci", overrides: list[dict] | None = None) -> config_mod.Config:
        """Resolve defaults <- DEFAULTS <- PRESETS[preset] <- overrides, strictly."""
        if preset not in self.presets:
            raise ConfigError(f"--preset {preset!r}: scene {self.name} has presets {', '.join(self.presets)}")
        data = config_mod.deep_merge(getattr(self.module, "DEFAULTS", {}), self.presets[preset])
        for o in overrides or []:
            data = config_mod.deep_merge(data, o)
        cfg = config_mod.load(data, self.module.Params)
        validate = getattr(self.module, "validate", None)
        if validate is not None:
            validate(cfg)
        return cfg

    def build(self, cfg):
        return self.module.build(cfg)

    def measure(self, sim) -> dict:
        """One row of series.csv: the scene's ``measure(sim)``, or else the time, the step and the
        top speed of the last step."""
        own = getattr(self.module, "measure", None)
        if own is not None:
            return own(sim)
        return {"t": sim.t, "step": sim.step, "vmax": float(sim.last.get("vmax", 0.0))}

    def summarize(self, series, cfg, layout) -> dict:
        """run.json's summary: the scene's ``summarize(series, cfg, layout)``, or else the top speed
        over the series."""
        own = getattr(self.module, "summarize", None)
        if own is not None:
            return own(series, cfg, layout)
        vmax = float(max(series["vmax"])) if len(series.get("vmax", [])) else 0.0
        return {"vmax_max": vmax, "headline": f"top speed {vmax:.3g} m/s"}

    @property
    def doc(self) -> str:
        return (self.module.__doc__ or "").strip()


def _scene_line(err: BaseException, path: Path) -> int | None:
    """The line of the scene file where ``err`` was raised (the deepest frame in that file)."""
    tb, line = err.__traceback__, None
    while tb is not None:
        if Path(tb.tb_frame.f_code.co_filename).resolve() == path.resolve():
            line = tb.tb_lineno
        tb = tb.tb_next
    return line


def load(name: str) -> Scene:
    path = find(name)
    spec = importlib.util.spec_from_file_location(f"tmps_scene_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except SyntaxError as err:
        raise ConfigError(f"scene file {path}, line {err.lineno}: {err.msg}") from err
    except TmpsError:
        raise
    except Exception as err:  # noqa: BLE001 - any failure of a user's file is reported as one line
        line = _scene_line(err, path)
        raise ConfigError(f"scene file {path}{f', line {line}' if line else ''}: {type(err).__name__}: {err}") from err
    for attr in ("Params", "PRESETS", "build"):
        if not hasattr(module, attr):
            raise SceneNotFound(f"{path}: not a tmps scene (missing {attr})")
    return Scene(name=path.stem, path=path, module=module)
