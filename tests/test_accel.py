"""numba as an accelerator (biped_env.accel): nothing compiles at import, only the kernels an env
and a controller call compile, an unwritable cache costs one warning, and the same source run
interpreted (BIPED5AFC_JIT=0) gives the compiled trajectories bit for bit. Each case runs in a
fresh interpreter (the mode is read at import; numba must not be imported yet)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from biped_env import accel

ROOT = Path(__file__).resolve().parents[1]

# Short episodes of both worlds, a vector env with sensor noise and the controllers with laws in
# kernels; one sha256 over the actions and observations of each.
_EPISODES = """
import hashlib, json
import numpy as np
import gymnasium as gym
import biped_env, controllers
from biped_env.pinned.vector import Biped5AFCVectorEnv
from biped_env.sim.sensors import REALISTIC_NOISE

def run(env, ctrl, steps):
    digest = hashlib.sha256()
    obs, _ = env.reset(seed=4)
    ctrl.reset()
    for _ in range(steps):
        action = ctrl(obs)
        digest.update(np.ascontiguousarray(action).tobytes())
        obs, reward, *_ = env.step(action)
        for key in sorted(obs):
            digest.update(np.ascontiguousarray(obs[key]).tobytes())
        digest.update(np.asarray(reward, dtype=np.float64).tobytes())
    return digest.hexdigest()

out = {}
env = gym.make("Biped5AFC-v0", sensor_noise=REALISTIC_NOISE)
out["pinned-afc"] = run(env, controllers.AFCCAController.from_env(env), 150)
out["pinned-pd"] = run(env, controllers.PDController.from_env(env), 50)
env = gym.make("Biped5Walk-v0")
out["walk-afc"] = run(env, controllers.AFCCAController.from_env(env), 400)
out["walk-ct"] = run(env, controllers.ComputedTorqueController.from_env(env), 50)
env = Biped5AFCVectorEnv(3, sensor_noise=REALISTIC_NOISE, backend="rollout")
out["vector-afc"] = run(env, controllers.AFCCAController.from_env(env), 40)
print(json.dumps(out))
"""


def _python(code: str, **env_vars: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter on this checkout (compiled kernels unless ``env_vars``
    say otherwise)."""
    env = {key: value for key, value in os.environ.items() if key != accel.ENV_VAR}
    env.update(PYTHONPATH=str(ROOT), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), **env_vars)
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
                          cwd=ROOT)


def _last_json(result: subprocess.CompletedProcess) -> dict:
    return json.loads(result.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_interpreted_kernels_give_the_compiled_trajectories_bit_for_bit():
    """BIPED5AFC_JIT=0: numba is never imported, and every episode's actions and observations
    hash the same as compiled."""
    interpreted = _last_json(_python(_EPISODES + "\nimport sys; assert 'numba' not in sys.modules\n"
                                     "from biped_env import accel; assert not accel.enabled()\n",
                                     BIPED5AFC_JIT="0"))
    compiled = _last_json(_python(_EPISODES))
    assert interpreted == compiled


def test_nothing_compiles_at_import_and_an_env_compiles_only_what_it_calls(tmp_path):
    """After ``import biped_env, controllers`` numba is not even imported and no kernel has a
    compiled signature; a pinned episode with AFC-CA compiles its own kernels, no walking one."""
    code = """
import json, sys
import biped_env, controllers
from biped_env import accel
state = {"numba_at_import": "numba" in sys.modules, "compiled_at_import": accel.compiled_kernels(),
         "declared": [k.qualified_name for k in accel.kernels()]}
import gymnasium as gym
env = gym.make("Biped5AFC-v0")
ctrl = controllers.AFCCAController.from_env(env)
obs, _ = env.reset(seed=0)
for _ in range(5):
    obs, *_ = env.step(ctrl(obs))
state["compiled_after"] = accel.compiled_kernels()
def signatures(name):
    module, attr = name.rsplit(".", 1)
    return len(getattr(sys.modules[module], attr).signatures)
state["signatures"] = {name: signatures(name) for name in state["compiled_after"]}
print(json.dumps(state))
"""
    state = _last_json(_python(code, NUMBA_CACHE_DIR=str(tmp_path)))
    assert not state["numba_at_import"]
    assert state["compiled_at_import"] == []
    assert len(state["declared"]) >= 15  # the three kernel modules' kernels, declared
    after = state["compiled_after"]
    assert "controllers.kernels.afc_step_one" in after
    assert not any(name.startswith("biped_env.walking") for name in after)
    assert "controllers.kernels.afc_step" not in after and "controllers.kernels.pd_step" not in after
    assert set(state["signatures"].values()) == {1}  # one compile per kernel, its declared signature


def test_without_a_writable_cache_the_kernels_run_uncached_after_one_warning(tmp_path):
    """Where numba finds no place for its cache (read-only site-packages and HOME; simulated
    with numba's own locator list narrowed to one that never applies), import works, the episode
    runs, and exactly one AccelWarning says so."""
    code = """
import json, warnings
warnings.simplefilter("always")
with warnings.catch_warnings(record=True) as caught:
    import biped_env, controllers
    import gymnasium as gym
    env = gym.make("Biped5AFC-v0")
    ctrl = controllers.PDController.from_env(env)
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, *_ = env.step(ctrl(obs))
from biped_env import accel
print(json.dumps({"warnings": [str(w.category.__name__) + ": " + str(w.message) for w in caught
                               if issubclass(w.category, accel.AccelWarning)],
                  "compiled": len(accel.compiled_kernels())}))
"""
    out = _last_json(_python(code, NUMBA_CACHE_DIR=str(tmp_path),
                             NUMBA_CACHE_LOCATOR_CLASSES="IPythonCacheLocator"))
    assert len(out["warnings"]) == 1 and "no locator available" in out["warnings"][0]
    assert out["compiled"] >= 4
    assert not any(tmp_path.iterdir())  # nothing was cached


def test_a_kernel_stub_compiles_at_its_first_call_and_hands_over_to_numba():
    """The module's name is rebound to numba's dispatcher at the first call; a reference taken
    before keeps working through the stub."""
    if not accel.enabled():
        pytest.skip("kernels interpreted here")
    import numpy as np

    from biped_env.sim import kernels

    after, before = np.array([1.0, 2.0]), np.array([0.5, 2.5])
    advance = np.empty(2)
    stubs = {stub.qualified_name: stub for stub in accel.kernels()}
    stub = stubs["biped_env.sim.kernels.clocks_advanced"]
    assert not stub(after, before, advance)  # (compiles now, if no test did before)
    assert advance.tolist() == [0.5, -0.5]
    assert kernels.clocks_advanced is stub.target and stub.target.signatures
    assert "compiled" in repr(stub)
