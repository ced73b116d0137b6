"""Terrains (biped_env.terrain): checked parameters, and MuJoCo geometry whose surface is the
profile h(x) the env measures falls and heights against (ray casts onto the compiled model)."""

import math

import mujoco
import numpy as np
import pytest

from biped_env.model.mjcf import asset_path
from biped_env.terrain import Composite, Flat, Rough, Slope, Steps, as_terrain


def compiled(terrain, seed=0):
    spec = mujoco.MjSpec.from_file(str(asset_path("biped5_walk.xml")))
    terrain.build(spec, spec.geom("floor"))
    model = spec.compile()
    if terrain.seeded:
        terrain.resample(model, np.random.default_rng(seed))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def surface(model, data, x):
    """Height of the first static geom under (x, 0) from above, m (the robot excluded)."""
    geom = np.zeros(1, np.int32)
    group = np.array([1, 0, 0, 0, 0, 0], np.uint8)  # group 0: floor and terrain; the robot is 2–4
    down = np.array([0.0, 0.0, -1.0])
    return 5.0 - mujoco.mj_ray(model, data, np.array([x, 0.0, 5.0]), down, group, 1, -1, geom)


TERRAINS = [Flat(), Slope(4.0), Slope(-2.5), Steps([0.04, -0.07], [1.5, 2.7]), Rough(0.03, 0.4),
            Slope(1.0) + Steps([-0.02], [1.5]), Slope(-1.0) + Rough(0.02, 0.5)]


@pytest.mark.parametrize("terrain", TERRAINS, ids=repr)
def test_the_geometry_is_the_profile(terrain):
    model, data = compiled(terrain)
    rng = np.random.default_rng(1)
    xs = np.concatenate([[0.0, 0.2], rng.uniform(-1.0, 12.0, 40)])
    got = np.array([surface(model, data, x) for x in xs])
    # Planes and boxes are exact; a heightfield stores float32 samples every 5 mm and interpolates.
    tol = 1e-9 if isinstance(terrain, (Flat, Slope, Steps)) else 2e-5
    np.testing.assert_allclose(got, terrain.height(xs), rtol=0, atol=tol)
    assert terrain.height(0.0) == pytest.approx(0.0, abs=1e-12)  # the start is on level 0


def test_step_edges_are_where_asked():
    t = Steps([0.05, -0.1], [1.5, 3.0])
    model, data = compiled(t)
    for x, want in ((1.499, 0.0), (1.501, 0.05), (2.999, 0.05), (3.001, -0.05)):
        assert surface(model, data, x) == pytest.approx(want, abs=1e-12)


def test_slope_is_uphill_for_positive_degrees():
    assert Slope(3.0).height(1.0) == pytest.approx(math.tan(math.radians(3.0)))
    assert Slope(-3.0).height(1.0) < 0


def test_rough_ground_follows_the_seed_and_its_amplitude():
    t, x = Rough(0.04, 0.5), np.linspace(0, 20, 4001)

    def ground(seed):
        t.draw(np.random.default_rng(seed))
        return t.height(x)

    a, b, c = ground(3), ground(3), ground(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.ptp(a) == pytest.approx(0.04, rel=0.05)  # peak to peak, less the flat start's blend
    assert np.all(a[x < 0.5] == 0.0)  # flat start


@pytest.mark.parametrize("make, name", [
    (lambda: Rough(0.02, -0.5), "wavelength"), (lambda: Rough(float("nan"), 0.5), "amplitude"),
    (lambda: Rough(-0.01, 0.5), "amplitude"), (lambda: Slope(float("inf")), "degrees"),
    (lambda: Slope(45.0), "degrees"), (lambda: Steps([0.02, 0.03], [2.0, 1.0]), "increasing"),
    (lambda: Steps([0.02], [1.0, 2.0]), "same"), (lambda: Steps([float("nan")], [1.0]), "heights"),
    (lambda: Steps([0.02], [-1.0]), "at"), (lambda: Steps([], []), "length"),
    (lambda: Slope("2"), "degrees"), (lambda: as_terrain("flat"), "terrain"),
])
def test_bad_terrain_names_the_parameter(make, name):
    with pytest.raises((TypeError, ValueError), match=name):
        make()


def test_sums_flatten_and_drop_flat():
    t = Flat() + Slope(1.0) + (Steps([0.01], [1.0]) + Flat())
    assert isinstance(t, Composite) and [type(p) for p in t.parts] == [Slope, Steps]
    x = np.linspace(0, 3, 7)
    np.testing.assert_allclose(t.height(x), Slope(1.0).height(x) + Steps([0.01], [1.0]).height(x))
