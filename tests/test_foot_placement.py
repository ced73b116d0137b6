"""The ALIP foot-placement layer (controllers/foot_placement.py): the undisturbed walk is the
inner controller's, the ALIP's momentum prediction against MuJoCo's, checked parameters, and a
batch equal to single runs bit for bit."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from biped_env.walking.env import Biped5WalkEnv
from biped_env.walking.vector import Biped5WalkVectorEnv
from biped_env.world.disturbances import TorsoImpulse
from controllers import REGISTRY, WRAPPERS
from controllers.foot_placement import FootPlacement, FootPlacementParams


def mean_speed(ctrl, seconds: float = 10.0) -> float:
    """The hip's mean forward speed (m/s) over ``seconds`` s from reset(seed=0)."""
    env = Biped5WalkEnv()
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    for _ in range(int(round(seconds / env.dt))):
        obs, _, terminated, _, _ = env.step(ctrl(obs))
        assert not terminated
    return float(env.data.qpos[0] - env.sim.start_qpos[0]) / seconds


def speeds(kind: str) -> tuple[float, float]:
    env = Biped5WalkEnv()
    return mean_speed(REGISTRY[kind].from_env(env)), mean_speed(FootPlacement.from_env(env, inner=kind))


def test_undisturbed_speed_afc() -> None:
    """No disturbance, 10 s: AFC-CA with the layer walks within 2 % of AFC-CA's speed."""
    plain, layered = speeds("afc")
    assert abs(layered - plain) <= 0.02 * plain, (plain, layered)


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(set(REGISTRY) - {"afc"}))
def test_undisturbed_speed_every_inner(kind: str) -> None:
    plain, layered = speeds(kind)
    assert abs(layered - plain) <= 0.02 * plain, (kind, plain, layered)


def true_momentum(env: Biped5WalkEnv, stance: int) -> float:
    """The robot's angular momentum about the stance foot's contact point (kg·m²/s, about +y),
    from MuJoCo: the subtree momentum about the CoM plus m·(c − p) × v."""
    mujoco.mj_subtreeVel(env.model, env.data)
    root = env.model.body("torso").id
    com, vel = env.data.subtree_com[root], env.data.subtree_linvel[root]
    foot = env.foot_positions()[stance]
    radius = env.model.geom_size[env.model.geom(f"foot_{stance}").id, 0]
    arm = com - np.array([foot[0], 0.0, foot[1] - radius])
    mass = env.model.body_subtreemass[root]
    return float(env.data.subtree_angmom[root][1] + mass * (arm[2] * vel[0] - arm[0] * vel[2]))


@pytest.mark.parametrize("impulse", [0.0, 6.0])
def test_alip_prediction_matches_mujoco(impulse: float) -> None:
    """Over whole steps (undisturbed, and the step of a 6 N·s forward push at phase 0.25), the
    layer's L (encoders) matches MuJoCo's momentum about the contact point within 2 %, and its
    prediction of L at the end of the step matches the simulated L just before touchdown within
    5 %, at every control step with the stance foot on the floor after the impact's settle time."""
    push = TorsoImpulse(impulse=impulse, duration=0.02, phase=0.25, step=1) if impulse else None
    env = Biped5WalkEnv(disturbance=push)
    fp = FootPlacement.from_env(env, inner="afc")
    obs, _ = env.reset(seed=0)
    fp.reset()
    rows, checked = [], 0
    for _ in range(2000):
        stance = int(obs["stance"][0])
        truth = true_momentum(env, stance)
        usable = obs["foot_contact"][0] == 1.0 and obs["time_in_step"][0] >= fp.params.settle_time
        pushing = push is not None and env.disturbance.start_time is None or (
            push is not None and env.disturbance.torso_force(env.time) is not None)  # (the env keeps a copy)
        action = fp(obs)
        if pushing:
            rows = []  # the prediction is checked from the end of the push on
        elif usable:
            rows.append((fp.last["momentum"][0], fp.last["predicted"][0], truth))
        obs, _, terminated, _, info = env.step(action)
        assert not terminated
        if info["touchdown"]:
            if rows and info["step_count"] in (2, 3):
                measured, predicted, truth_t = np.array(rows).T
                final = truth_t[-1]  # L just before the touchdown
                assert np.max(np.abs(measured - truth_t)) <= 0.02 * np.max(np.abs(truth_t))
                assert np.max(np.abs(predicted - final)) <= 0.05 * final
                checked += 1
            rows = []
    assert checked == 2


@pytest.mark.parametrize(("name", "value"), [
    ("gain", 0.0), ("gain", 3.0), ("gain", float("nan")), ("deadband", -0.1), ("step_min", 0.0),
    ("step_max", -1.0), ("knee_min", 1.5), ("freeze_phase", 0.0), ("settle_time", -1.0),
    ("smoothing", -0.01), ("height", 0.0), ("momentum", -5.0), ("gain", "one"), ("gain", True),
    ("normal_force", 1.0), ("normal_force", -0.1), ("friction", 0.0), ("friction", float("inf")),
])
def test_bad_parameters_are_named(name: str, value) -> None:
    with pytest.raises(ValueError, match=name):
        FootPlacementParams(**{name: value})


def test_ground_force_prediction_matches_mujoco() -> None:
    """Undisturbed, 2 s: the saturation's one-step prediction of the floor's force on the stance
    foot (the pivot model plus the last step's residual) matches the next measured ``ground_force``
    (MuJoCo's contact sensor): median error ≤ 2 N, 95th percentile ≤ 10 N (the weight is 314 N)."""
    env = Biped5WalkEnv()
    fp = FootPlacement.from_env(env, inner="afc")
    obs, _ = env.reset(seed=0)
    fp.reset()
    errors = []
    for _ in range(2000):
        action = fp(obs)
        predicted = fp.last["ground_force_predicted"][0].copy()
        obs, _, terminated, _, info = env.step(action)
        assert not terminated
        if obs["foot_contact"][0] == 1.0 and not info["touchdown"] and obs["time_in_step"][0] > 0.05:
            errors.append(np.abs(obs["ground_force"] - predicted).max())
    assert len(errors) > 1000
    assert np.median(errors) <= 2.0 and np.percentile(errors, 95) <= 10.0, (np.median(errors),
                                                                             np.percentile(errors, 95))


def test_saturation_keeps_the_stance_foot_down() -> None:
    """A 12 N·s forward push over 20 ms at phase 0.5: AFC-CA alone drives its joints to the torque
    limit, the floor's force leaves the friction cone and the stance foot's contact switch opens
    (a fall follows); the layer's saturation keeps the switch closed and the robot walks on."""
    def run(layered: bool) -> tuple[bool, bool]:
        env = Biped5WalkEnv(disturbance=TorsoImpulse(impulse=12.0, duration=0.02, phase=0.5, step=1))
        ctrl = FootPlacement.from_env(env, inner="afc") if layered else REGISTRY["afc"].from_env(env)
        obs, _ = env.reset(seed=0)
        ctrl.reset()
        lifted = fell = False
        while True:
            obs, _, fell, _, info = env.step(ctrl(obs))
            start = env.disturbance.start_time
            if start is not None and info["time"] - start <= 0.05:
                lifted |= obs["foot_contact"][0] == 0.0
            if fell or (start is not None and info["time"] - start >= 1.0):
                return lifted, fell
    assert run(False) == (True, True)
    assert run(True) == (False, False)


def test_bad_arguments() -> None:
    env = Biped5WalkEnv()
    with pytest.raises(ValueError, match="step_min"):
        FootPlacementParams(step_min=0.6, step_max=0.5)
    with pytest.raises(TypeError, match="unrecognized parameters"):
        FootPlacement.from_env(env, inner="afc", gian=1.0)
    with pytest.raises(ValueError, match="kind"):
        FootPlacement.from_env(env, inner="nope")
    with pytest.raises(TypeError, match="inner"):
        FootPlacement.from_env(env, inner=3)
    with pytest.raises(TypeError, match="gait"):
        FootPlacement.from_env(env.plant, inner="afc")
    assert WRAPPERS["fp"] is FootPlacement


def test_batch_equals_single_runs() -> None:
    """A vector env of N = 3 (no push, 4 and 7 N·s forward pushes) under one batched layer gives
    the actions of three single envs under three layers, bit for bit, over 1.5 s."""
    pushes = [None] + [TorsoImpulse(impulse=j, duration=0.02, phase=0.25, step=1) for j in (4.0, 7.0)]
    vec = Biped5WalkVectorEnv(3, disturbance=pushes)
    batch = FootPlacement.from_env(vec, inner="afc")
    singles = [Biped5WalkEnv(disturbance=p) for p in pushes]
    layers = [FootPlacement.from_env(env, inner="afc") for env in singles]
    obs, _ = vec.reset(seed=[0, 0, 0])
    single_obs = [env.reset(seed=0)[0] for env in singles]
    batch.reset()
    for layer in layers:
        layer.reset()
    moved = np.zeros(3, dtype=bool)
    for _ in range(1500):
        actions = batch(obs)
        one = np.array([layer(o) for layer, o in zip(layers, single_obs, strict=True)])
        np.testing.assert_array_equal(actions, one)
        moved |= batch.last["step_length"] != batch.nominal_step
        obs, _, terminated, truncated, _ = vec.step(actions)
        single_obs = [env.step(a)[0] for env, a in zip(singles, one, strict=True)]
        assert not (terminated.any() or truncated.any())
    assert moved[1:].all()  # the pushed copies stepped differently


@pytest.mark.slow  # (main's policy: the benchmarks' --quick runs are slow tests)
def test_stepping_study_quick(tmp_path) -> None:
    """``python -m benchmarks.stepping --quick`` writes the JSON, the figure and the report."""
    from benchmarks.stepping.__main__ import main

    res = main(["--quick", "--out", str(tmp_path), "--doc", str(tmp_path / "stepping.md")])
    assert (tmp_path / "stepping.png").stat().st_size > 0
    text = (tmp_path / "stepping.md").read_text()
    assert "AFC-CA" in text and "forward@0.5" in text
    cells = res["controllers"]["afc"]["fp"]["pushes"]["forward@0.5"]["cells"]
    assert all(cell["outcome"] in ("walked", "stalled", "fell") for cell in cells)
    assert res["seed"] == 0 and "versions" in res and "machine" in res
