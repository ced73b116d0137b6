"""Property-based tests (hypothesis) of the env's contract (issue 6):

* random valid kwargs construct an env that resets and steps;
* random actions, extreme finite ones included, never crash ``step`` and never give a non-finite
  observation or reward without ``info["unstable"]``;
* random invalid kwargs always raise the documented error: TypeError for a value of the wrong
  type or an unknown keyword, ValueError for a bad value, the message naming the parameter.
"""

from __future__ import annotations

import inspect
import math
import os
import tempfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import biped_env  # noqa: F401  (registers Biped5AFC-v0)
from biped_env.model.params import RABBIT
from biped_env.pinned.env import Biped5AFCEnv
from biped_env.sim.sensors import REALISTIC_NOISE, SensorConfig
from biped_env.world.disturbances import (
    BandLimitedNoise,
    Combined,
    PulseTrain,
    Sinusoid,
    StepDisturbance,
    TorsoPush,
)
from biped_env.world.references import SinusoidReference

# Examples per property: modest by default so the suite stays fast; BIPED_FUZZ_EXAMPLES=2000 for a hunt.
EXAMPLES = int(os.environ.get("BIPED_FUZZ_EXAMPLES", "40"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
INFO_KEYS = {"time", "disturbance", "joint_torque", "tracking_error", "unstable", "termination_reason",
             "action_clipped", "mujoco_warnings", "reward_survive", "reward_tracking", "reward_ctrl",
             "ground_force", "cop", "foot_tipping", "foot_slipping"}
SENSOR_FIELDS = [f for f in SensorConfig.__dataclass_fields__]
ENV_KWARGS = set(inspect.signature(Biped5AFCEnv.__init__).parameters) - {"self"}


@pytest.fixture(scope="module", autouse=True)
def _no_mujoco_log_in_repo():
    """MuJoCo writes MUJOCO_LOG.TXT into the working directory on a warning: keep it out of the repo."""
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(tmp)
        yield
        os.chdir(cwd)


def finite(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


# ---------------------------------------------------------------------------------- valid kwargs
def disturbances() -> st.SearchStrategy:
    axes = st.none() | st.lists(st.integers(0, 4), min_size=1, max_size=5, unique=True)
    amplitude = finite(-200.0, 200.0)
    start = finite(0.0, 0.05)
    single = st.one_of(
        st.builds(PulseTrain, amplitude, finite(0.005, 1.0), finite(1e-3, 1.0), axes, start),
        st.builds(StepDisturbance, amplitude, axes, start),
        st.builds(Sinusoid, amplitude, finite(0.1, 50.0), axes, start),
        st.builds(BandLimitedNoise, finite(0.0, 50.0), finite(0.1, 100.0), axes, start),
        st.builds(TorsoPush, finite(-500.0, 500.0), start, finite(1e-3, 0.05)),
    )
    return st.one_of(st.none(), st.just("paper"), single,
                     st.lists(single, min_size=1, max_size=3).map(lambda parts: Combined(*parts)))


def sensor_noises() -> st.SearchStrategy:
    noise = st.fixed_dictionaries({}, optional={
        "accel_noise": finite(0.0, 1.0), "accel_bandwidth": st.none() | finite(1.0, 2000.0),
        "accel_resolution": st.none() | finite(1e-4, 0.1), "current_noise": finite(0.0, 0.5),
        "current_resolution": st.none() | finite(1e-4, 0.1), "encoder_noise": finite(0.0, 1e-3),
        "encoder_resolution": st.none() | finite(1e-5, 1e-2), "encoder_rate_noise": finite(0.0, 0.1),
    })
    return st.one_of(st.none(), st.just(REALISTIC_NOISE), noise, noise.map(lambda d: SensorConfig(**d)))


@st.composite
def valid_kwargs(draw) -> dict:
    kwargs: dict = {}
    timestep = draw(st.sampled_from([0.0005, 0.001, 0.002]))
    kwargs["timestep"] = timestep
    if draw(st.booleans()):
        kwargs["control_period"] = draw(st.sampled_from([None, timestep, 2 * timestep, 5 * timestep]))
    ankle = draw(st.booleans())
    kwargs["actuated_ankle"] = ankle
    n = 5 if ankle else 4
    kwargs["torque_limit"] = draw(finite(1.0, 1e4) | st.lists(finite(1.0, 1e4), min_size=n, max_size=n))
    optional = {
        "current_limit": st.none() | finite(1.0, 1e5),
        "current_lag": st.none() | finite(1e-4, 0.02),
        "reference": st.none() | st.lists(finite(-0.5, 0.5), min_size=5, max_size=5)
        | st.builds(SinusoidReference, st.lists(finite(0.0, 0.2), min_size=5, max_size=5), finite(0.1, 5.0)),
        "disturbance": disturbances(),
        "sensor_noise": sensor_noises(),
        "ctrl_cost_weight": finite(0.0, 10.0),
        "theta_limit": finite(0.1, 3.2),
        "reset_noise_scale": finite(0.0, 0.05),
        "params": st.just(RABBIT) | finite(0.5, 2.0).map(RABBIT.scaled),
        "width": st.integers(1, 640),
        "height": st.integers(1, 480),
        "camera": st.sampled_from(["side", "track", -1, 0, 1]),
        "render_fast": st.booleans(),
        "render_mode": st.sampled_from([None, "rgb_array", "depth_array"]),
    }
    for name, strategy in optional.items():
        if draw(st.booleans()):
            kwargs[name] = draw(strategy)
    return kwargs


def _check_step(env, result) -> None:
    obs, reward, terminated, truncated, info = result
    assert set(info) == INFO_KEYS
    assert isinstance(reward, float) and math.isfinite(reward)
    assert terminated == info["unstable"] and truncated is False
    obs_finite = all(np.isfinite(v).all() for v in obs.values())
    assert obs_finite or info["unstable"], "non-finite observation without unstable"
    if obs_finite:
        assert env.observation_space.contains(obs)


@FUZZ
@given(kwargs=valid_kwargs(), seed=st.integers(0, 2**32 - 1), steps=st.integers(1, 25))
def test_random_valid_kwargs_construct_an_env_that_steps(kwargs, seed, steps):
    env = Biped5AFCEnv(**kwargs)
    obs, info = env.reset(seed=seed)
    assert env.observation_space.contains(obs) and info["unstable"] is False
    assert env.action_space.shape == ((5,) if kwargs["actuated_ankle"] else (4,))
    plant = env.plant
    for _ in range(steps):
        # The PD law of the paper through diag(H) (eq. 2–4), so the robot mostly stays up.
        a = 900.0 * (obs["theta_ref"] - obs["theta"]) - 60.0 * obs["theta_dot"]
        result = env.step(plant.action_from_axis_torque(plant.inertia_diag * a))
        _check_step(env, result)
        obs = result[0]
    env.close()


# ---------------------------------------------------------------------------------- random actions
# A few envs, built once: default, one whose limits let extreme actions through to MuJoCo, and a
# noisy passive-ankle one with frame skipping.
_ENVS = {
    "default": lambda: Biped5AFCEnv(),
    "unlimited": lambda: Biped5AFCEnv(torque_limit=1e300, theta_limit=1e6, ctrl_cost_weight=1.0),
    "noisy_passive": lambda: Biped5AFCEnv(actuated_ankle=False, sensor_noise=REALISTIC_NOISE,
                                          control_period=0.003, current_lag=0.001,
                                          disturbance=BandLimitedNoise(50.0)),
}
_BUILT: dict = {}


def _env(name: str) -> Biped5AFCEnv:
    if name not in _BUILT:
        _BUILT[name] = _ENVS[name]()
    return _BUILT[name]


EXTREME = st.sampled_from([0.0, -0.0, 5e-324, -5e-324, 1e-300, 1.0, 1e4, -1e4, 1e6, 3.4e38, -3.4e38,
                           1e300, -1e300, 1.7976931348623157e308, -1.7976931348623157e308])


def actions(n: int) -> st.SearchStrategy:
    element = st.floats(allow_nan=False, allow_infinity=False) | EXTREME
    f64 = hnp.arrays(np.float64, (n,), elements=element)
    f32 = hnp.arrays(np.float32, (n,), elements=st.floats(allow_nan=False, allow_infinity=False, width=32))
    ints = hnp.arrays(np.int64, (n,), elements=st.integers(-(2**63), 2**63 - 1))
    as_list = st.lists(element, min_size=n, max_size=n)
    return st.one_of(f64, f32, ints, as_list)


@FUZZ
@given(data=st.data(), name=st.sampled_from(sorted(_ENVS)), seed=st.integers(0, 2**32 - 1))
def test_random_actions_never_crash_and_never_hide_nonfinite_values(data, name, seed):
    env = _env(name)
    env.reset(seed=seed)
    sequence = data.draw(st.lists(actions(env.action_space.shape[0]), min_size=1, max_size=30))
    for action in sequence:
        result = env.step(action)
        _check_step(env, result)
        clipped_expected = bool(np.any(np.abs(np.asarray(action, dtype=np.float64)) > env.sim.torque_limit))
        if not result[2]:
            assert result[4]["action_clipped"] == clipped_expected
    obs, info = env.reset(seed=seed)  # always a clean start afterwards
    assert info["unstable"] is False and all(np.isfinite(v).all() for v in obs.values())
    assert env.time == 0.0 and not env.step(np.zeros(env.action_space.shape))[2]


# ---------------------------------------------------------------------------------- invalid kwargs
NOT_A_NUMBER = st.one_of(st.text(max_size=5), st.lists(finite(0.1, 1.0), max_size=3), st.booleans(),
                         st.just({}), st.just(object()))
NON_POSITIVE = st.one_of(st.floats(max_value=0.0, allow_nan=False), st.just(math.nan), st.just(math.inf),
                         st.integers(max_value=0))
NEGATIVE = st.one_of(st.floats(max_value=-1e-300, allow_nan=False), st.just(math.nan), st.just(math.inf),
                     st.integers(max_value=-1))


@st.composite
def invalid_kwargs(draw) -> tuple[dict, type, str]:
    """(kwargs, the documented error type, text the message names)."""
    case = draw(st.sampled_from([
        "positive", "nonneg", "torque_limit", "reference", "sensor_noise", "unknown", "bool_flag",
        "disturbance", "size", "render_mode", "control_period",
    ]))
    if case == "positive":
        name = draw(st.sampled_from(["timestep", "current_limit", "current_lag", "theta_limit"]))
        bad_type = draw(st.booleans())
        value = draw(NOT_A_NUMBER if bad_type else NON_POSITIVE)
        return {name: value}, TypeError if bad_type else ValueError, name
    if case == "nonneg":
        name = draw(st.sampled_from(["ctrl_cost_weight", "reset_noise_scale"]))
        bad_type = draw(st.booleans())
        value = draw((NOT_A_NUMBER | st.none()) if bad_type else NEGATIVE)
        return {name: value}, TypeError if bad_type else ValueError, name
    if case == "torque_limit":
        kind = draw(st.sampled_from(["type", "sign", "length"]))
        if kind == "type":
            value = draw(st.text(max_size=5) | st.booleans()
                         | st.lists(st.booleans(), min_size=5, max_size=5))
            return {"torque_limit": value}, TypeError, "torque_limit"
        if kind == "sign":
            return {"torque_limit": draw(NON_POSITIVE.filter(lambda v: not isinstance(v, bool)))}, \
                ValueError, "torque_limit"
        n = draw(st.integers(0, 9).filter(lambda k: k not in (1, 5)))
        return {"torque_limit": draw(st.lists(finite(1.0, 100.0), min_size=n, max_size=n))}, \
            ValueError, "torque_limit"
    if case == "reference":
        kind = draw(st.sampled_from(["type", "length", "value"]))
        if kind == "type":
            value = draw(st.text(max_size=5) | st.lists(st.booleans(), min_size=5, max_size=5))
            return {"reference": value}, TypeError, "reference"
        if kind == "length":
            n = draw(st.integers(0, 9).filter(lambda k: k != 5))
            return {"reference": draw(st.lists(finite(-1.0, 1.0), min_size=n, max_size=n))}, \
                ValueError, "reference"
        values = draw(st.lists(finite(-1.0, 1.0), min_size=5, max_size=5))
        values[draw(st.integers(0, 4))] = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
        return {"reference": values}, ValueError, "reference"
    if case == "sensor_noise":
        kind = draw(st.sampled_from(["key", "value", "type"]))
        if kind == "key":
            key = draw(st.text(min_size=1, max_size=12).filter(lambda k: k not in SENSOR_FIELDS))
            return {"sensor_noise": {key: 0.1}}, ValueError, "sensor_noise"
        field = draw(st.sampled_from(SENSOR_FIELDS))
        if kind == "value":
            return {"sensor_noise": {field: draw(NEGATIVE)}}, ValueError, field
        return {"sensor_noise": {field: draw(st.text(max_size=3) | st.booleans())}}, TypeError, field
    if case == "unknown":
        identifier = st.from_regex(r"[a-z_][a-z0-9_]{0,15}", fullmatch=True)
        name = draw(identifier.filter(lambda k: k not in ENV_KWARGS))
        return {name: draw(st.integers() | st.none())}, TypeError, name
    if case == "bool_flag":
        name = draw(st.sampled_from(["actuated_ankle", "render_fast"]))
        value = draw(st.integers() | st.text(max_size=3) | st.none())
        return {name: value}, TypeError, "actuated_ankle" if name == "actuated_ankle" else "fast"
    if case == "disturbance":  # a string other than "paper" is a bad value; anything else a bad type
        if draw(st.booleans()):
            return {"disturbance": draw(st.text(max_size=6).filter(lambda s: s != "paper"))}, \
                ValueError, "disturbance"
        value = draw(finite(-1.0, 1.0) | st.lists(finite(0.0, 1.0), max_size=5).map(np.array))
        return {"disturbance": value}, TypeError, "disturbance"
    if case == "size":
        name = draw(st.sampled_from(["width", "height"]))
        return {name: draw(st.integers(max_value=0))}, ValueError, name
    if case == "render_mode":
        mode = draw(st.text(max_size=10).filter(lambda m: m not in ("human", "rgb_array", "depth_array")))
        return {"render_mode": mode}, ValueError, "render_mode"
    # control_period: not a whole number of timesteps, or not positive
    timestep = draw(st.sampled_from([0.001, 0.002]))
    factor = draw(finite(-10.0, 10.0).filter(lambda f: abs(f - round(f)) > 1e-6 or f <= 0.5))
    return {"timestep": timestep, "control_period": factor * timestep}, ValueError, "control_period"


@settings(max_examples=2 * EXAMPLES, deadline=None)
@given(case=invalid_kwargs())
def test_random_invalid_kwargs_raise_the_documented_error(case):
    kwargs, error, name = case
    with pytest.raises(error) as info:
        Biped5AFCEnv(**kwargs)
    assert type(info.value) is error, f"{kwargs} raised {type(info.value).__name__}: {info.value}"
    assert name in str(info.value), f"{kwargs}: message {info.value!s} does not name {name!r}"


# ---------------------------------------------------------------------------------- batched vector env
_RENDER_KWARGS = ("width", "height", "camera", "render_fast", "render_mode")


@settings(max_examples=max(10, EXAMPLES // 2), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kwargs=valid_kwargs(), n=st.integers(1, 4), backend=st.sampled_from(["loop", "rollout"]),
       data=st.data())
def test_batched_vector_env_keeps_the_contract(kwargs, n, backend, data):
    """The same properties for Biped5AFCVectorEnv: random valid kwargs, random extreme actions,
    every copy either finite or flagged unstable, rewards finite, never an exception."""
    vector = pytest.importorskip("biped_env.pinned.vector")
    kwargs = {k: v for k, v in kwargs.items() if k not in _RENDER_KWARGS}
    envs = vector.Biped5AFCVectorEnv(n, backend=backend, **kwargs)
    envs.reset(seed=data.draw(st.integers(0, 2**32 - 1)))
    nu = envs.single_action_space.shape[0]
    element = st.floats(allow_nan=False, allow_infinity=False) | EXTREME
    for action in data.draw(st.lists(hnp.arrays(np.float64, (n, nu), elements=element), min_size=1,
                                     max_size=8)):
        obs, reward, terminated, truncated, info = envs.step(action)
        assert np.isfinite(reward).all()
        finite = np.ones(n, dtype=bool)
        for value in obs.values():
            finite &= np.isfinite(value.reshape(n, -1)).all(axis=1)
        assert np.all(finite | info["unstable"]), "non-finite observation without unstable"
    envs.close()
