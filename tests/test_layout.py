"""The package layout's promises to users: public module paths, the moved paths' aliases, and
the core contract both worlds implement."""

import importlib
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest

import biped_env
from biped_env.sim.base import SimCore

MOVED = {
    "biped_env.env": "biped_env.pinned.env",
    "biped_env.vector": "biped_env.pinned.vector",
    "biped_env.walk_env": "biped_env.walking.env",
    "biped_env.sensors": "biped_env.sim.sensors",
    "biped_env.gait": "biped_env.world.gait",
    "biped_env.dynamics": "biped_env.model.dynamics",
    "biped_env.actuators": "biped_env.model.actuators",
    "biped_env.params": "biped_env.model.params",
}


@pytest.mark.parametrize("old", sorted(MOVED))
def test_a_moved_module_path_warns_and_is_the_new_module(old):
    import sys

    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=MOVED[old]):
        module = importlib.import_module(old)
    assert module is importlib.import_module(MOVED[old])


def test_old_foot_path_keeps_its_names():
    import sys

    sys.modules.pop("biped_env.foot", None)
    with pytest.warns(DeprecationWarning, match="biped_env.model.foot"):
        foot = importlib.import_module("biped_env.foot")
    from biped_env.model.foot import FootParams
    from biped_env.sim.foot_reaction import ground_reaction

    assert foot.FootParams is FootParams and foot.ground_reaction is ground_reaction


@pytest.mark.parametrize("public, home", [("biped_env.disturbances", "biped_env.world.disturbances"),
                                          ("biped_env.references", "biped_env.world.references")])
def test_public_world_modules_are_the_world_modules_without_a_warning(public, home):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        module = importlib.import_module(public)
    assert module is importlib.import_module(home)
    # A pickled disturbance names its real module, so it loads whichever path the user imported.
    pulse = module.paper_disturbance(5.0) if hasattr(module, "paper_disturbance") else None
    if pulse is not None:
        assert pickle.loads(pickle.dumps(pulse)).__class__ is pulse.__class__


def test_public_names_stay_importable():
    from biped_env.rl import make_rl_env  # noqa: F401

    assert biped_env.Biped5AFCEnv.__module__ == "biped_env.pinned.env"
    assert biped_env.Biped5WalkEnv.__module__ == "biped_env.walking.env"
    for env_id in ("Biped5AFC-v0", "Biped5Walk-v0"):
        assert env_id in gym.registry


@pytest.mark.parametrize("env_id", ["Biped5AFC-v0", "Biped5Walk-v0"])
def test_both_cores_implement_the_one_contract(env_id):
    env = gym.make(env_id)
    sim = env.unwrapped.sim
    assert isinstance(sim, SimCore)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        sim.check_actions(np.full(env.action_space.shape, np.nan))
    env.step(env.action_space.sample() * 0.0)
    assert sim.times()[0] == pytest.approx(sim.time_of(0)) == pytest.approx(sim.clock(0))
    clone = pickle.loads(pickle.dumps(sim))
    assert isinstance(clone, type(sim)) and clone.clock(0) == sim.clock(0)
    env.close()
