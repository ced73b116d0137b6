"""The MJCF model against the parameter table and an independent derivation of eq. (1)."""

import mujoco
import numpy as np
import pytest

from biped_env.model.axes import AXIS_NAMES
from biped_env.model.dynamics import LinkDynamics
from biped_env.model.mjcf import ModelConfig, asset_path
from biped_env.model.params import RABBIT, LinkParams
from biped_env.pinned.model import load_model

RNG = np.random.default_rng(20261213)


@pytest.fixture(scope="module")
def compiled():
    model, index = load_model()
    return model, index, mujoco.MjData(model)


def _link_inertia(model, data, index):
    """D = A⁻ᵀ·M·A⁻¹: MuJoCo's joint-space mass matrix in link coordinates."""
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    a_inv = np.linalg.inv(index.axis_from_joint)
    return a_inv.T @ mass @ a_inv


def test_total_mass_is_32_kg(compiled):
    model, _, _ = compiled
    assert model.body_subtreemass[0] == pytest.approx(32.0, abs=1e-12)
    assert RABBIT.total_mass == pytest.approx(32.0)


def test_shipped_xml_matches_the_parameter_table():
    """The numbers written in biped5.xml are RABBIT's (before load_model re-applies them)."""
    raw = mujoco.MjModel.from_xml_path(str(asset_path("biped5.xml")))
    for k, link in enumerate(RABBIT.links):
        body = raw.body(AXIS_NAMES[k])
        assert body.mass[0] == pytest.approx(link.mass)
        assert body.inertia[1] == pytest.approx(link.inertia)  # about the hinge axis y
        assert abs(body.ipos[2]) == pytest.approx(link.com)
    assert raw.body("stance_thigh").pos[2] == pytest.approx(RABBIT.links[0].length)
    assert raw.body("torso").pos[2] == pytest.approx(RABBIT.links[1].length)
    assert raw.body("swing_shank").pos[2] == pytest.approx(-RABBIT.links[3].length)


def test_axis_map_is_lower_triangular_ones(compiled):
    _, index, _ = compiled
    np.testing.assert_array_equal(index.axis_from_joint, np.tril(np.ones((5, 5))))


def test_inertia_matrix_matches_lagrangian_derivation(compiled):
    """MuJoCo's M(q) mapped to link coordinates equals the closed-form D(θ) of eq. (1)."""
    model, index, data = compiled
    dyn = LinkDynamics(RABBIT)
    for _ in range(20):
        data.qpos[:] = RNG.uniform(-np.pi, np.pi, 5)
        mujoco.mj_forward(model, data)
        theta = index.axis_from_joint @ data.qpos
        np.testing.assert_allclose(_link_inertia(model, data, index), dyn.mass_matrix(theta),
                                   rtol=0, atol=1e-12)


def test_bias_forces_match_lagrangian_derivation(compiled):
    """MuJoCo's qfrc_bias mapped to the axes equals h(θ, θ̇) + G(θ)."""
    model, index, data = compiled
    dyn = LinkDynamics(RABBIT)
    a_inv_t = np.linalg.inv(index.axis_from_joint).T
    for _ in range(20):
        data.qpos[:] = RNG.uniform(-np.pi, np.pi, 5)
        data.qvel[:] = RNG.uniform(-5, 5, 5)
        mujoco.mj_forward(model, data)
        theta, theta_dot = index.axis_from_joint @ data.qpos, index.axis_from_joint @ data.qvel
        expected = dyn.coriolis(theta, theta_dot) + dyn.gravity(theta)
        np.testing.assert_allclose(a_inv_t @ data.qfrc_bias, expected, rtol=0, atol=1e-10)


def test_inertia_diagonal_is_constant_and_closed_form(compiled):
    model, index, data = compiled
    diagonals = []
    for _ in range(20):
        data.qpos[:] = RNG.uniform(-np.pi, np.pi, 5)
        mujoco.mj_forward(model, data)
        diagonals.append(np.diag(_link_inertia(model, data, index)))
    np.testing.assert_allclose(np.ptp(diagonals, axis=0), 0.0, atol=1e-12)
    # Hand derivation (docs/model.md): D_ii = I_i + m_i c_i² + (mass beyond link i)·l_i²
    m1, m2, m3, m4, m5 = RABBIT.masses
    (l1, l2, _, l4, _), links = (lk.length for lk in RABBIT.links), RABBIT.links
    hand = [
        links[0].inertia + m1 * links[0].com ** 2 + (m2 + m3 + m4 + m5) * l1**2,
        links[1].inertia + m2 * links[1].com ** 2 + (m3 + m4 + m5) * l2**2,
        links[2].inertia + m3 * links[2].com ** 2,
        links[3].inertia + m4 * links[3].com ** 2 + m5 * l4**2,
        links[4].inertia + m5 * links[4].com ** 2,
    ]
    np.testing.assert_allclose(diagonals[0], hand, rtol=1e-12)


def test_random_torques_raise_no_mujoco_warning(compiled):
    model, _, _ = compiled
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    for _ in range(3000):  # 3 s
        data.ctrl[:] = rng.uniform(-80, 80, model.nu)  # torque commands, N·m
        mujoco.mj_step(model, data)
    assert np.all(data.warning.number == 0)
    assert np.all(np.isfinite(data.qpos))


def test_other_parameter_set_is_applied():
    heavier = RABBIT.scaled(mass=2.0)
    model, index = load_model(ModelConfig(params=heavier))
    assert model.body_subtreemass[0] == pytest.approx(64.0)
    data = mujoco.MjData(model)
    data.qpos[:] = RNG.uniform(-1, 1, 5)
    mujoco.mj_forward(model, data)
    theta = index.axis_from_joint @ data.qpos
    np.testing.assert_allclose(_link_inertia(model, data, index),
                               LinkDynamics(heavier).mass_matrix(theta), atol=1e-12)


def test_unactuated_ankle_removes_its_motor():
    model, index = load_model(ModelConfig(actuated_ankle=False))
    assert model.nu == 4
    assert index.actuated_joints == (1, 2, 3, 4)


def test_link_params_validate():
    with pytest.raises(ValueError, match="mass"):
        LinkParams("x", mass=-1.0, length=0.4, inertia=0.1, com=0.2)
    with pytest.raises(ValueError, match="com"):
        LinkParams("x", mass=1.0, length=0.4, inertia=0.1, com=0.5)


def test_missing_and_broken_model_files_name_the_file(tmp_path):
    missing = tmp_path / "nope.xml"
    with pytest.raises(FileNotFoundError, match="nope.xml"):
        load_model(ModelConfig(xml_file=missing))
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ValueError, match="broken.xml"):
        load_model(ModelConfig(xml_file=broken))


def test_assets_readme_quotes_the_computed_inertia_diagonal():
    """The diag(H) written in assets/README.md is what the model gives (not a stale number)."""
    import re

    text = asset_path("README.md").read_text() if asset_path("README.md").exists() else ""
    match = re.search(r"diag\(H\) = \(([^)]*)\) kg·m²", text)
    assert match, "assets/README.md must quote diag(H)"
    quoted = [float(x) for x in match.group(1).split(",")]
    np.testing.assert_allclose(quoted, LinkDynamics(RABBIT).inertia_diag, atol=5e-4)
