"""Hostile --set values: each is refused with one line or accepted, and accepted ones run two steps; never a traceback.

Every one of the ``COUNT`` values drawn goes through the config and the scene's build; ``RUN`` of
the accepted ones, drawn too, run two steps (each run compiles the kernels for its own fields: all
of them would take minutes).
"""

import dataclasses
import math

import numpy as np
import pytest

from tmps import config
from tmps.app import scene
from tmps.errors import TmpsError
from tmps.simulation import Simulation

#: keys that set the problem's size (particle count): refused or accepted, but not run here, where a
#: legal edge value (d = 0.1 mm) would allocate billions of particles
SIZE = {("numerics", "spacing")}
SEED, COUNT, RUN = 2026, 300, 12


def _values(f):
    """Strings a user might type for field ``f``: its range's edges, just outside them, the middle,
    wrong types, non-finite numbers; each choice and a wrong one."""
    m, default = f.metadata, f.default
    if isinstance(default, bool):
        return ["true", "false", "1", "maybe", '"true"', "null"]
    if m.get("choices"):
        return [f'"{c}"' for c in m["choices"]] + ['"bogus"', "3", '""']
    if isinstance(default, tuple):
        return ["[1, 2, 3]", "[0, 0, -9.81]", "[1, 2]", '["a", 0, 0]', "[1e400, 0, 0]", "[101, 0, 0]", "5"]
    if isinstance(default, (int, float)):
        lo, hi = m.get("lo"), m.get("hi")
        out = ["abc", "NaN", "Infinity", "-Infinity", "1e400", "null", "[1]", '"1"']
        for edge, sign in ((lo, -1), (hi, 1)):
            if edge is not None:
                step = max(abs(edge) * 1e-3, 1e-9)
                out += [repr(edge), repr(edge + sign * step)]
        if lo is not None and hi is not None:
            out.append(repr(0.5 * (lo + hi)) if isinstance(default, float) else repr(int((lo + hi) // 2)))
        return out
    return ['"x"', "1", '""']


def _cases():
    sc = scene.load("hydrostatic")
    fields = [(name, f) for name, cls in config.SECTIONS.items() for f in dataclasses.fields(cls)]
    fields += [("scene", f) for f in dataclasses.fields(sc.module.Params)]
    cases = [(sec, f.name, v) for sec, f in fields for v in _values(f)]
    rng = np.random.default_rng(SEED)
    return [cases[k] for k in sorted(rng.choice(len(cases), size=min(COUNT, len(cases)), replace=False))]


@pytest.mark.slow
def test_random_set_values_run_two_steps_or_are_refused_in_one_line():
    sc = scene.load("hydrostatic")
    refused = ran = accepted = 0
    rng = np.random.default_rng(SEED + 1)
    for section, key, raw in _cases():
        text = f"{section}.{key}={raw}"
        try:
            cfg = sc.config("ci", [config.parse_assignment(text), {"run": {"max_steps": 2}}])
            layout = sc.build(cfg)
            accepted += 1
            if (section, key) in SIZE or section == "scene" or ran >= RUN or rng.random() > 0.4:
                continue
            with Simulation(cfg, layout) as sim:
                for _ in range(2):
                    sim.advance()
                assert all(math.isfinite(v) for v in (sim.t, sim.dt)), text
            ran += 1
        except TmpsError as err:  # ConfigError, StabilityError, SceneError: a message for the user
            msg = str(err)
            assert msg and "\n" not in msg and "Traceback" not in msg, (text, msg)
            refused += 1
    # the draw covers both outcomes in earnest (measured with this seed: 214 of the first 271 refused)
    assert refused > 150 and accepted > 40 and ran == RUN, (refused, accepted, ran)
