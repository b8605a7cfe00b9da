"""Geometry builders: box obstacles and walls made from meshes (numpy only, no Taichi)."""

import numpy as np
import pytest
import trimesh

from tmps.boundaries import geometry
from tmps.boundaries.meshes import nearest_surface
from tmps.state import Kind

D = 0.01


def _sorted(x, *arrays):
    order = np.lexsort(np.round(x / D * 2).T)
    return (x[order], *(a[order] for a in arrays))


def test_box_obstacle_has_its_layers_and_outward_unit_normals():
    # a 10 x 8 x 6 spacing box, one wall and two dummy layers: the wall layer is the box's surface
    # lattice (all points minus the 8 x 6 x 4 inside it), the dummies the next two shells
    lo, hi = np.array([0.1, 0.0, 0.0]), np.array([0.2, 0.08, 0.06])
    x, kind, normal = geometry.box_obstacle(lo, hi, D)
    assert (kind == Kind.WALL).sum() == 10 * 8 * 6 - 8 * 6 * 4
    assert (kind == Kind.DUMMY).sum() == 8 * 6 * 4 - 4 * 2 * 0  # the two shells take the whole rest
    assert np.isfinite(normal).all() and np.allclose(np.linalg.norm(normal, axis=1), 1.0, atol=1e-12)
    # out of the box: a face particle's normal is its face's, and every normal leaves the centre
    centre = (lo + hi) / 2
    assert ((x - centre) * normal).sum(1).min() > 0
    face = (kind == Kind.WALL) & (np.abs(x[:, 2] - (hi[2] - D / 2)) < 1e-9) & \
        (np.abs(x[:, 0] - centre[0]) < 0.03) & (np.abs(x[:, 1] - centre[1]) < 0.02)
    assert face.any() and np.allclose(normal[face], [0, 0, 1])
    # a corner particle's normal is the diagonal (three faces equally near)
    corner = np.all(np.abs(x - (hi - D / 2)) < 1e-9, axis=1)
    assert np.allclose(normal[corner], np.ones(3) / np.sqrt(3))


def test_box_thinner_than_its_layers_has_no_nan_normal():
    # 3 spacings thick with 3 layers: the middle plane is equally near two opposite faces
    x, kind, normal = geometry.box_obstacle((0, 0, 0), (0.03, 0.05, 0.07), D)
    assert len(x) == 3 * 5 * 7 and np.isfinite(normal).all()
    assert np.allclose(np.linalg.norm(normal, axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("lo,hi", [((0.1, 0.0, 0.0), (0.2, 0.08, 0.06)), ((0.0, 0.0, 0.0), (0.3, 0.3, 0.2))])
def test_mesh_wall_of_a_box_is_the_box_obstacle(lo, hi):
    # the same solid built two ways must give the same particles, kinds and normals: the mesh
    # route's inside test, nearest-surface distance and edge bisectors against the box's exact ones
    lo, hi = np.asarray(lo), np.asarray(hi)
    box = trimesh.creation.box(extents=hi - lo)
    box.apply_translation((lo + hi) / 2)
    a = _sorted(*geometry.box_obstacle(lo, hi, D))
    b = _sorted(*geometry.mesh_wall(box, D))
    assert len(a[0]) == len(b[0])
    assert np.allclose(a[0], b[0], atol=1e-12) and (a[1] == b[1]).all()
    assert np.abs(a[2] - b[2]).max() < 1e-9


@pytest.mark.slow  # 18 s: winding numbers of a sphere's mesh over the lattice around it
def test_mesh_wall_outside_a_sphere_is_a_vessel_with_inward_normals():
    # a sphere as a vessel: layer k holds the points (k + 1/2) d +- d/2 from the surface, so the
    # three layers lie within 3.5 d outside it and the wall layer within 1.5 d; the facets lie
    # inside the sphere by under 0.2 % of r; every normal points back toward the centre
    r = 0.1
    ball = trimesh.creation.icosphere(subdivisions=3, radius=r)
    x, kind, normal = geometry.mesh_wall(ball, D, solid="outside", origin=(D / 4, D / 4, D / 4))
    dist = np.linalg.norm(x, axis=1)
    assert dist.min() > r * 0.99 and dist.max() < r + 3.5 * D
    assert np.linalg.norm(x[kind == Kind.WALL], axis=1).max() < r + 1.5 * D
    assert np.isfinite(normal).all()
    assert ((x / dist[:, None]) * normal).sum(1).max() < -0.95


def test_nearest_surface_against_brute_force():
    # the vectorised closest point on triangles, against a dense sampling of each triangle
    rng = np.random.default_rng(3)
    tri = rng.normal(size=(5, 3, 3))
    pts = rng.normal(size=(40, 3)) * 2
    _, dist, _ = nearest_surface(pts, tri)
    u, v = np.meshgrid(np.linspace(0, 1, 301), np.linspace(0, 1, 301))
    keep = u + v <= 1
    u, v = u[keep], v[keep]
    samples = (tri[:, None, 0] + u[None, :, None] * (tri[:, None, 1] - tri[:, None, 0])
               + v[None, :, None] * (tri[:, None, 2] - tri[:, None, 0])).reshape(-1, 3)
    brute = np.sqrt(((pts[:, None, :] - samples[None]) ** 2).sum(-1)).min(1)
    # the sampling is 1/300 of a triangle's size: it can only overestimate, by about that
    assert (dist <= brute + 1e-12).all() and np.abs(dist - brute).max() < 0.02


def test_open_mesh_is_refused():
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    box.update_faces(np.arange(len(box.faces)) > 0)  # one face gone
    with pytest.raises(Exception, match="not watertight"):
        geometry.mesh_wall(box, D)


def test_a_tank_side_of_a_fraction_of_spacings_is_refused_naming_the_sizes_that_fit():
    # 3.22 m at d = 0.04 m is 80.5 spacings: the far wall would be dummies only, so it is refused
    from tmps.errors import ConfigError

    with pytest.raises(ConfigError, match=r"side x = 3\.22 m is 80\.5 spacings of 0\.04 m.*\(3\.2 or 3\.24 m\)"):
        geometry.tank((3.22, 0.4, 1.0), 0.04)
    geometry.tank((3.2, 0.4, 1.01), 0.04)  # an open top may stand at any height


@pytest.mark.parametrize("case", ["nan_position", "zero_normal", "duplicate", "dummy_face"])
def test_layout_checks_name_the_first_offender(case):
    # each broken layout is refused before any allocation with one message naming the particle
    from tmps.boundaries.checks import check_layout
    from tmps.errors import ConfigError
    from tmps.state import Kind

    d = 0.02
    x, kind, normal = geometry.assemble(geometry.tank((0.2, 0.2, 0.2), d), geometry.fluid_block((0, 0, 0), (0.2, 0.2, 0.1), d))
    if case == "nan_position":
        x[7] = np.nan
        want = "particle 7 has a non-finite position"
    elif case == "zero_normal":
        k = int(np.nonzero(kind == Kind.DUMMY)[0][3])
        normal[k] = 0.0
        want = f"dummy particle {k} .* has normal \\[0.0, 0.0, 0.0\\]"
    elif case == "duplicate":
        x = np.vstack([x, x[-1:] + [0.001, 0, 0]])
        kind, normal = np.append(kind, kind[-1]), np.vstack([normal, normal[-1:]])
        want = "are 0.05 d apart, under 0.5 d"
    elif case == "dummy_face":  # the far x wall without its wall layer: two dummy layers alone
        keep = ~((kind == Kind.WALL) & (x[:, 0] > 0.2))
        x, kind, normal = x[keep], kind[keep], normal[keep]
        want = r"dummy particle \d+ at \[0\.2[23].* has no wall particle within 3 d"
    with pytest.raises(ConfigError, match=want):
        check_layout(x, kind, normal, d)
    if case == "duplicate":
        check_layout(x[:-1], kind[:-1], normal[:-1], d)  # the layout without it passes


def test_unbacked_dummy_search_agrees_with_brute_force():
    # a dummy is backed when a wall particle's lattice cell is within 3 cells of its own on every axis
    from tmps.boundaries.checks import BACKED_REACH, unbacked_dummy
    from tmps.state import Kind

    rng = np.random.default_rng(7)
    d = 0.1
    for trial in range(30):
        x = rng.random((150, 3)) * 2.0
        kind = np.where(rng.random(150) < 0.15, Kind.WALL, Kind.DUMMY)
        cell = np.floor((x - x.min(axis=0)) / d).astype(int)
        near = (np.abs(cell[:, None] - cell[None]).max(axis=-1) <= BACKED_REACH) & (kind[None] == Kind.WALL)
        bare = (kind == Kind.DUMMY) & ~near.any(axis=1)
        got = unbacked_dummy(x, kind, d)
        assert got == (int(np.argmax(bare)) if bare.any() else None), trial


def test_closest_pair_search_agrees_with_brute_force():
    from tmps.boundaries.checks import closest_pair_below

    rng = np.random.default_rng(5)
    for trial in range(30):
        x = rng.random((200, 3))
        dist = np.linalg.norm(x[:, None] - x[None], axis=-1) + np.eye(len(x)) * 9
        got = closest_pair_below(x, 0.04)
        assert (got is not None) == bool((dist < 0.04).any()), trial
        if got is not None:
            assert got[2] == pytest.approx(dist[got[0], got[1]]) and got[2] < 0.04


def test_a_lattice_past_the_available_memory_is_refused_before_numpy_allocates_it():
    # 0.2 m cubed at d = 0.1 mm is 8e9 points: refused with the estimate and the largest spacing that
    # fits (here against a stated 1 GB), not left to the out-of-memory killer
    from tmps.boundaries.checks import check_memory
    from tmps.errors import ConfigError

    with pytest.raises(ConfigError, match=r"numerics.spacing = 0.0001 m: about 8e\+09 particles"):
        geometry.lattice((0, 0, 0), (0.2, 0.2, 0.2), 1e-4)
    with pytest.raises(ConfigError, match=r"more than the 1 GB available; the largest spacing that fits is about 0.00"):
        check_memory(1e6, 1e-3, available=1e9)
    check_memory(1e5, 1e-3, available=1e9)  # 0.8 GB fits


def test_a_layout_particle_outside_the_domain_box_is_named_before_anything_is_allocated():
    # a domain box that cuts through the water (its top at 5 cm, the water 16 cm deep) would make
    # the first step's escape check stop the run; it is refused at construction, naming a particle
    from tmps.app import scene
    from tmps.errors import ConfigError
    from tmps.simulation import Simulation

    sc = scene.load("hydrostatic")
    cfg = sc.config("ci")
    layout = sc.build(cfg)
    layout.hi = (layout.hi[0], layout.hi[1], 0.05)
    with pytest.raises(ConfigError, match=r"scene: particle \d+ at \[.*\] lies outside the domain box"):
        Simulation(cfg, layout)
