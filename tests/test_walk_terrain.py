"""Biped5Walk-v0 on terrain (biped_env.terrain): the keyword, the ground the hip height and the falls
refer to, seeded heightfields per copy, and the three controllers walking slopes and a step-down;
the privileged observation keys."""

from __future__ import annotations

import math
import types
import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import biped_env  # noqa: F401  (registers the envs)
from biped_env.terrain import Flat, Rough, Slope, Steps
from biped_env.walking.core import WALK_OBS_LAYOUT, check_gait_slope
from controllers import AFCCAController, ComputedTorqueController, PDController

WALK_KEYS = tuple(WALK_OBS_LAYOUT)
CONTROLLERS = {"pd": PDController, "afc": AFCCAController, "ct": ComputedTorqueController}


def run(env, ctrl, steps, seed=0):
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    hips, info = [], {}
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(ctrl(obs))
        hips.append((env.unwrapped.data.qpos[0], env.unwrapped.data.qpos[1], obs["hip_height"][0]))
        if terminated or truncated:
            break
    return info, np.array(hips)


@pytest.mark.parametrize("bad", ["slope", 2.0, Flat])
def test_bad_terrain_raises_naming_it_before_building(bad, monkeypatch):
    import biped_env.walking.core as core

    def no_build(*args, **kwargs):
        raise AssertionError("a model was built")

    monkeypatch.setattr(core, "load_floor_model", no_build)
    with pytest.raises(TypeError, match="terrain"):
        gym.make("Biped5Walk-v0", terrain=bad)
    with pytest.raises(TypeError, match="terrain"):
        gym.make_vec("Biped5Walk-v0", num_envs=2, terrain=bad)


def test_bad_terrain_parameters_name_them():
    with pytest.raises(ValueError, match="wavelength"):
        Rough(0.01, -0.1)
    with pytest.raises(ValueError, match="at"):
        Steps([0.01, 0.01], [2.0, 1.0])
    with pytest.raises(ValueError, match="degrees"):
        Slope(float("nan"))


@pytest.mark.parametrize("terrain", [Slope(1.0), Slope(-2.0), Steps([-0.02], [1.5]), Rough(0.01, 0.5)],
                         ids=repr)
def test_hip_height_is_above_the_ground_under_the_hip(terrain):
    env = gym.make("Biped5Walk-v0", terrain=terrain)
    _, hips = run(env, PDController.from_env(env), 1500)
    ground = env.unwrapped.sim.terrains[0]
    x, z, observed = hips.T
    np.testing.assert_allclose(observed, z - ground.height(x), atol=1e-4)  # hfield: linear between samples
    assert len(hips) == 1500  # the contacts on terrain geoms are the feet's: no body-contact fall


def test_the_env_keeps_its_own_terrain():
    terrain = Rough(0.02, 0.5)
    env = gym.make("Biped5Walk-v0", terrain=terrain)
    env.reset(seed=3)
    assert env.unwrapped.sim.terrains[0] is not terrain
    assert not terrain._knots.any()  # the caller's terrain is not drawn


def hfield(model):
    adr = model.hfield_adr[model.hfield("terrain").id]
    return model.hfield_data[adr: adr + model.hfield_ncol[0] * 2].copy()


def test_rough_ground_is_drawn_from_the_reset_seed():
    env = gym.make("Biped5Walk-v0", terrain=Rough(0.02, 0.5))
    model = env.unwrapped.sim.models[0]
    env.reset(seed=1)
    first = hfield(model)
    env.reset(seed=2)
    assert not np.array_equal(first, hfield(model))
    env.reset(seed=1)
    np.testing.assert_array_equal(first, hfield(model))


def test_vector_copies_each_draw_their_own_ground_and_match_the_single_env():
    n, steps = 2, 300
    venv = gym.make_vec("Biped5Walk-v0", num_envs=n, terrain=Rough(0.02, 0.5))
    sim = venv.unwrapped.sim
    assert sim.models[0] is not sim.models[1]
    ctrl = PDController.from_env(venv)
    obs, _ = venv.reset(seed=10)
    ctrl.reset()
    assert not np.array_equal(hfield(sim.models[0]), hfield(sim.models[1]))
    traj = []
    for _ in range(steps):
        obs, *_ = venv.step(ctrl(obs))
        traj.append(obs["theta"].copy())
    traj = np.array(traj)
    for i in range(n):
        env = gym.make("Biped5Walk-v0", terrain=Rough(0.02, 0.5))
        single = PDController.from_env(env)
        o, _ = env.reset(seed=10 + i)
        single.reset()
        np.testing.assert_array_equal(hfield(env.unwrapped.sim.models[0]), hfield(sim.models[i]))
        for k in range(steps):
            o, *_ = env.step(single(o))
            np.testing.assert_array_equal(o["theta"], traj[k, i])


def test_flat_and_unseeded_terrains_share_one_model():
    venv = gym.make_vec("Biped5Walk-v0", num_envs=3, terrain=Slope(1.0))
    sim = venv.unwrapped.sim
    assert all(m is sim.model for m in sim.models)


def test_downhill_start_is_lifted_clear_of_the_ground():
    env = gym.make("Biped5Walk-v0", terrain=Slope(-2.0))
    env.reset(seed=0)
    sim = env.unwrapped.sim
    feet = env.unwrapped.foot_positions()
    r = sim.index.foot_radius
    lift = sim.start_lift[0]
    assert 0.5 * 0.37 * math.tan(math.radians(2.0)) < lift < 0.38 * math.tan(math.radians(2.0))
    clearance = feet[:, 1] - r - sim.terrains[0].height(feet[:, 0])
    assert clearance.min() == pytest.approx(0.0, abs=1e-12)  # the trailing foot just on the ground
    flat = gym.make("Biped5Walk-v0", terrain=Slope(1.0))
    flat.reset(seed=0)
    assert flat.unwrapped.sim.start_lift[0] == 0.0


def test_step_geometry_is_in_the_model():
    env = gym.make("Biped5Walk-v0", terrain=Steps([-0.02], [1.5]))
    model = env.unwrapped.model
    assert model.geom("terrain_step_0").type == mujoco.mjtGeom.mjGEOM_BOX


def test_a_slope_gait_warns_off_its_slope():
    """A slope gait expects its real slope: on another terrain slope (flat ground included) it warns;
    on its own slope, and a flat-ground gait on any terrain, it does not."""
    with pytest.warns(UserWarning, match="made for a 2° slope"):
        check_gait_slope(types.SimpleNamespace(slope_deg=2.0), Flat())
    with pytest.warns(UserWarning, match="slope of -2°"):
        check_gait_slope(types.SimpleNamespace(slope_deg=2.0), Slope(-2.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_gait_slope(types.SimpleNamespace(slope_deg=2.0), Slope(2.0))
        check_gait_slope(types.SimpleNamespace(slope_deg=0.0), Slope(2.0))  # a flat-ground gait: any terrain
        check_gait_slope(types.SimpleNamespace(), Steps([0.02], [1.0]))


@pytest.mark.slow
@pytest.mark.parametrize("terrain", [Slope(1.0), Slope(-2.0), Steps([-0.02], [1.5])], ids=repr)
@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_today_gait_walks_ten_seconds_on(name, terrain):
    env = gym.make("Biped5Walk-v0", terrain=terrain)
    info, hips = run(env, CONTROLLERS[name].from_env(env), 10_000)
    assert len(hips) == 10_000, f"{name} on {terrain!r}: {info['termination_reason']}"
    assert info["step_count"] >= 12
    assert hips[-1, 0] > 6.0  # m walked


@pytest.mark.parametrize("vector", [False, True])
def test_privileged_obs_false_drops_the_simulator_state(vector):
    """privileged_obs=False: no base_velocity (qvel) or hip_height (qpos) in the space or the
    observation; the other keys are the privileged env's, bit for bit."""
    from biped_env.walking.env import PRIVILEGED_KEYS

    def make(privileged):
        if vector:
            return gym.make_vec("Biped5Walk-v0", num_envs=2, privileged_obs=privileged)
        return gym.make("Biped5Walk-v0", privileged_obs=privileged)

    full, lean = make(True), make(False)
    space = lean.single_observation_space if vector else lean.observation_space
    assert set(space.spaces) == set(WALK_KEYS) - set(PRIVILEGED_KEYS)
    a, _ = full.reset(seed=4)
    b, _ = lean.reset(seed=4)
    action = np.zeros((2, 4)) if vector else np.zeros(4)
    for _ in range(50):
        assert set(b) == set(a) - set(PRIVILEGED_KEYS)
        assert lean.observation_space.contains(b)
        for key in b:
            np.testing.assert_array_equal(a[key], b[key])
        a, *_ = full.step(action)
        b, *_ = lean.step(action)


def test_privileged_obs_must_be_a_bool():
    with pytest.raises(TypeError, match="privileged_obs"):
        gym.make("Biped5Walk-v0", privileged_obs="no")
    with pytest.raises(TypeError, match="privileged_obs"):
        gym.make_vec("Biped5Walk-v0", num_envs=2, privileged_obs=0)


def _contact_profile(foot_pad=None, steps=1500):
    """(mid-stance sink m, mid-stance normal force N, peak normal force N) of a PD walk; foot_pad None:
    the default env's contact."""
    env = gym.make("Biped5Walk-v0", **({} if foot_pad is None else {"foot_pad": foot_pad}))
    base = env.unwrapped
    feet, touch = base.sim.index.foot_geom_ids, base.sim.index.touch_adr
    ctrl = PDController.from_env(env)
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    sinks, forces, peak = [], [], 0.0
    for _ in range(steps):
        obs, _, terminated, _, info = env.step(ctrl(obs))
        assert not terminated
        d = base.data
        st = int(obs["stance"][0])
        peak = max(peak, float(d.sensordata[touch].max()))
        if 0.3 < info["phase"] < 0.7:
            depths = [-d.contact[j].dist for j in range(d.ncon)
                      if feet[st] in (d.contact[j].geom1, d.contact[j].geom2)]
            sinks.append(max(depths))
            forces.append(d.sensordata[touch[st]])
    return float(np.mean(sinks)), float(np.mean(forces)), peak


def test_the_default_contact_sinks_as_the_floor_docstring_says():
    """biped_env/walking/model.py: on the default contact (foot_pad="switch") the stance foot sits
    0.125 mm deep in mid-stance (≈ 2.2·10⁶ N/m under ≈ 280 N: measured 0.1250-0.1265 mm over 10 s
    for PD, AFC-CA and CT) and impacts peak at 22.8-23.3 kN; the rigid contact sits 2-3 µm deep
    (here 1.5 s of PD)."""
    sink, force, peak = _contact_profile()
    assert 0.11e-3 < sink < 0.14e-3  # m
    assert 1.9e6 < force / sink < 2.5e6  # N/m
    assert 21e3 < peak < 25e3  # N
    rigid_sink, _, _ = _contact_profile("rigid")
    assert 1e-6 < rigid_sink < 4e-6


def test_the_compliant_pad_is_softer_and_lowers_the_impact():
    stiff_sink, stiff_force, stiff_peak = _contact_profile()
    pad_sink, pad_force, pad_peak = _contact_profile("compliant")
    assert stiff_sink < 0.5e-3 and 1e-3 < pad_sink < 3e-3  # m
    assert pad_force / pad_sink < 0.2 * stiff_force / stiff_sink  # N/m
    assert pad_peak < 0.2 * stiff_peak


def test_bad_foot_pads_name_it():
    from biped_env.walking.model import FootPad

    with pytest.raises(TypeError, match="foot_pad"):
        gym.make("Biped5Walk-v0", foot_pad="soft")
    with pytest.raises(ValueError, match="foot_pad.timeconst"):
        FootPad(timeconst=-1.0)
    with pytest.raises(ValueError, match="foot_pad.solimp"):
        FootPad(timeconst=0.01, solimp=(0.5, 1.5, 0.001))
