"""Small shared pieces for the tests: an inline PD law that does not depend on `controllers`, and the
comparison of a batched vector env's info with SyncVectorEnv's."""

import numpy as np


def inline_pd(plant, obs, kp=900.0, kd=60.0):
    """τ = Aᵀ·diag(H)·a with a from eq. (2): the paper's outer loop, written independently."""
    a = (obs["theta_ddot_ref"] + kd * (obs["theta_dot_ref"] - obs["theta_dot"])
         + kp * (obs["theta_ref"] - obs["theta"]))
    return plant.action_from_axis_torque(plant.inertia_diag * a)


def assert_info_equal(batch, sync, where):
    """A batched vector env's info against SyncVectorEnv's: the same keys, masks and values (arrays
    bit for bit, object arrays entry by entry, nested dicts such as final_info alike)."""
    assert set(batch) == set(sync), f"{where}: keys {sorted(set(batch) ^ set(sync))}"
    for key, expected in sync.items():
        got = batch[key]
        if isinstance(expected, dict):
            assert_info_equal(got, expected, f"{where}[{key}]")
        elif expected.dtype == object:
            assert got.dtype == object and len(got) == len(expected), f"{where}: {key}"
            for g, e in zip(got, expected, strict=True):
                if isinstance(e, dict):  # final_obs
                    for k in e:
                        np.testing.assert_array_equal(g[k], e[k], err_msg=f"{where}: {key}")
                else:
                    assert g == e, f"{where}: {key}: {got} != {expected}"
        else:
            assert got.shape == expected.shape, f"{where}: {key}"
            assert got.dtype.kind == expected.dtype.kind, f"{where}: {key} {got.dtype} vs {expected.dtype}"
            np.testing.assert_array_equal(got, expected, err_msg=f"{where}: {key}")
