"""RigidBodyDynamics, believed_model and with_payload against MuJoCo's inverse dynamics, the
closed-form equations of motion of assets/arm2.xml's header, and the parallel-axis theorem."""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np
import pytest

from lab.dynamics import RigidBodyDynamics, believed_model, with_payload
from lab.errors import LabError
from lab.sim import asset_path, load_model

# arm2.xml's header
L1, M1, M2, LC1, LC2, I1, I2, G = 0.5, 2.0, 1.5, 0.25, 0.20, 0.042, 0.020, 9.81
ARMS = ["arm2.xml", "arm7.xml"]
#: Relative agreement asked of two computations of the same torque.
RELATIVE = 1e-9


def random_states(model: mujoco.MjModel, count: int = 5, seed: int = 0):  # type: ignore[no-untyped-def]
    """(q, q̇, q̈) drawn inside the joint limits (a limit would add a constraint force)."""
    rng = np.random.default_rng(seed)
    n = model.nv
    low = np.where(model.jnt_limited, model.jnt_range[:, 0] * 0.9, -math.pi)
    high = np.where(model.jnt_limited, model.jnt_range[:, 1] * 0.9, math.pi)
    for _ in range(count):
        yield rng.uniform(low, high), rng.uniform(-3, 3, n), rng.uniform(-10, 10, n)


def mujoco_inverse(model: mujoco.MjModel, q, qd, qdd) -> mujoco.MjData:  # type: ignore[no-untyped-def]
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:], data.qacc[:] = q, qd, qdd
    mujoco.mj_inverse(model, data)
    return data


def assert_close(actual: np.ndarray, expected: np.ndarray, what: str) -> None:
    scale = max(1.0, float(np.max(np.abs(expected))))
    error = float(np.max(np.abs(np.asarray(actual) - expected)))
    assert error <= RELATIVE * scale, f"{what}: off by {error:.3g} (scale {scale:.3g})"


@pytest.mark.parametrize("arm", ARMS)
def test_mass_matrix_and_bias_give_mujocos_inverse_dynamics_plus_its_passive_forces(
    arm: str,
) -> None:
    # mj_inverse returns qfrc_inverse = M q̈ + qfrc_bias − qfrc_passive (the damping the model
    # has and RigidBodyDynamics leaves out), so M q̈ + bias is exactly qfrc_inverse + qfrc_passive.
    model = load_model(arm)
    dynamics = RigidBodyDynamics(model)
    for q, qd, qdd in random_states(model):
        data = mujoco_inverse(model, q, qd, qdd)
        assert np.any(data.qfrc_passive != 0), "the arm's joint damping should act"
        dynamics.update(q, qd)
        tau = dynamics.mass_matrix @ qdd + dynamics.velocity_terms_nm + dynamics.gravity_nm
        assert_close(tau, data.qfrc_inverse + data.qfrc_passive, f"{arm} at q = {q}")
        assert_close(dynamics.inverse_dynamics_nm(qdd), tau, "inverse_dynamics_nm")


@pytest.mark.parametrize("arm", ARMS)
def test_without_damping_the_model_is_mujocos_inverse_dynamics_itself(arm: str) -> None:
    model = load_model(arm)
    undamped = copy.deepcopy(model)
    undamped.dof_damping[:] = 0.0
    dynamics = RigidBodyDynamics(model)  # damping is not in it either way
    for q, qd, qdd in random_states(model, seed=1):
        data = mujoco_inverse(undamped, q, qd, qdd)
        dynamics.update(q, qd)
        assert_close(dynamics.inverse_dynamics_nm(qdd), data.qfrc_inverse, f"{arm} at q = {q}")
        assert_close(dynamics.bias_nm, data.qfrc_bias, "bias = MuJoCo's qfrc_bias")


def test_the_two_link_arm_matches_its_closed_form_equations_of_motion() -> None:
    dynamics = RigidBodyDynamics(load_model("arm2.xml"))
    for q, qd, _ in random_states(dynamics.model, seed=2):
        dynamics.update(q, qd)
        c2, h = math.cos(q[1]), M2 * L1 * LC2 * math.sin(q[1])
        m11 = I1 + I2 + M1 * LC1**2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2)
        m12 = I2 + M2 * (LC2**2 + L1 * LC2 * c2)
        mass = np.array([[m11, m12], [m12, I2 + M2 * LC2**2]])
        coriolis = np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
        s1, s12 = math.sin(q[0]), math.sin(q[0] + q[1])
        gravity = np.array([(M1 * LC1 + M2 * L1) * G * s1 + M2 * LC2 * G * s12, M2 * LC2 * G * s12])
        assert_close(dynamics.mass_matrix, mass, "M(q)")
        assert_close(dynamics.velocity_terms_nm, coriolis, "C(q, q̇) q̇")
        assert_close(dynamics.gravity_nm, gravity, "g(q)")


def test_the_mass_matrix_carries_the_joints_armature_on_its_diagonal() -> None:
    model = load_model("arm7.xml")
    bare = copy.deepcopy(model)
    bare.dof_armature[:] = 0.0
    with_armature, without = RigidBodyDynamics(model), RigidBodyDynamics(bare)
    q = np.array([0.3, 0.6, -0.2, 1.2, 0.4, 1.3, 0.8])
    with_armature.update(q)
    without.update(q)
    assert_close(
        with_armature.mass_matrix - without.mass_matrix, np.diag(model.dof_armature), "M − M₀"
    )


@pytest.mark.parametrize("arm", ARMS)
def test_gravity_torque_is_the_jacobian_transpose_of_every_links_weight(arm: str) -> None:
    model = load_model(arm)
    dynamics = RigidBodyDynamics(model)
    data = mujoco.MjData(model)
    jacobian = np.zeros((3, model.nv))
    for q, _, _ in random_states(model, seed=3):
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        expected = np.zeros(model.nv)
        for body in range(1, model.nbody):  # g = Σ J_comᵀ m g ẑ (the torque that holds it)
            mujoco.mj_jacBodyCom(model, data, jacobian, None, body)
            expected += jacobian.T @ np.array([0.0, 0.0, model.body_mass[body] * G])
        dynamics.update(q)
        assert_close(dynamics.gravity_nm, expected, f"{arm} at q = {q}")
        assert np.all(dynamics.velocity_terms_nm == 0), "at rest there are no velocity terms"


@pytest.mark.parametrize("arm", ARMS)
def test_coriolis_is_the_christoffel_form_for_which_mdot_minus_2c_is_skew(arm: str) -> None:
    model = load_model(arm)
    dynamics = RigidBodyDynamics(model)
    n, step = model.nv, 1e-6
    for q, qd, _ in random_states(model, count=3, seed=4):
        dynamics.update(q + step * qd)
        ahead = dynamics.mass_matrix.copy()
        dynamics.update(q - step * qd)
        mass_dot = (ahead - dynamics.mass_matrix) / (2 * step)  # Ṁ = ∂M/∂q · q̇
        dynamics.update(q, qd)
        coriolis = np.column_stack([dynamics.coriolis_nm(np.eye(n)[j]) for j in range(n)])
        skew = mass_dot - 2 * coriolis
        asymmetry = float(np.max(np.abs(skew + skew.T)))
        assert asymmetry < 1e-6 * max(1.0, float(np.max(np.abs(mass_dot)))), (
            f"Ṁ − 2C should be skew-symmetric, but (Ṁ − 2C) + its transpose reaches {asymmetry:.3g}"
        )
        assert_close(coriolis @ qd, dynamics.velocity_terms_nm, "C(q, q̇) q̇")


@pytest.mark.parametrize("arm", ARMS)
def test_a_mass_error_scales_the_links_inertia_and_gravity_by_the_same_factor(arm: str) -> None:
    model = load_model(arm)
    nominal, heavy = RigidBodyDynamics(model), RigidBodyDynamics(believed_model(model, 20.0))
    armature = np.diag(model.dof_armature)
    for q, qd, _ in random_states(model, count=3, seed=5):
        nominal.update(q, qd)
        heavy.update(q, qd)
        assert_close(heavy.mass_matrix - armature, 1.2 * (nominal.mass_matrix - armature), "M")
        assert_close(heavy.gravity_nm, 1.2 * nominal.gravity_nm, "g")
        assert_close(heavy.velocity_terms_nm, 1.2 * nominal.velocity_terms_nm, "C q̇")


def test_believed_model_with_no_error_is_an_exact_copy_and_leaves_the_model_alone() -> None:
    model = load_model("arm7.xml")
    masses = model.body_mass.copy()
    copied = believed_model(model)
    assert copied is not model
    assert np.array_equal(copied.body_mass, masses) and np.array_equal(
        copied.body_inertia, model.body_inertia
    )
    believed_model(model, -30.0, payload_kg=2.0)
    assert np.array_equal(model.body_mass, masses), "the given model must not change"


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (
            {"mass_error_pct": -100.0},
            "mass_error_pct must be a finite percentage > -100 %, got -100.0",
        ),
        ({"mass_error_pct": math.nan}, "got nan"),
        ({"payload_kg": -0.5}, "payload_kg must be a finite mass >= 0 kg, got -0.5"),
        ({"payload_kg": 1.0, "site": "nowhere"}, "the model has no site 'nowhere'"),
    ],
)
def test_believed_model_rejects_an_impossible_error_naming_it(
    arguments: dict[str, object], message: str
) -> None:
    with pytest.raises(LabError, match=message):
        believed_model(load_model("arm2.xml"), **arguments)  # type: ignore[arg-type]


#: One hinge, a body whose inertia is *not* diagonal in its frame (MuJoCo stores principal
#: moments and a rotated body_iquat) and a site off its centre of mass.
TILTED = """
<mujoco>
  <worldbody>
    <site name="fixed"/>
    <body name="link" pos="0 0 1">
      <joint type="hinge" axis="0 1 0"/>
      <inertial pos="0.1 -0.05 0.2" mass="2.0" fullinertia="0.05 0.04 0.03 0.01 -0.005 0.008"/>
      <site name="tool" pos="0.3 0.1 -0.2"/>
    </body>
  </worldbody>
</mujoco>
"""
TILTED_MASS, TILTED_COM = 2.0, np.array([0.1, -0.05, 0.2])
TILTED_INERTIA = np.array([[0.05, 0.01, -0.005], [0.01, 0.04, 0.008], [-0.005, 0.008, 0.03]])
TOOL = np.array([0.3, 0.1, -0.2])


def inertia_of(model: mujoco.MjModel, body: int) -> np.ndarray:
    """The body's full inertia about its centre of mass, in the body frame [kg·m²]."""
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, model.body_iquat[body])
    rotation_matrix = rotation.reshape(3, 3)
    return rotation_matrix @ np.diag(model.body_inertia[body]) @ rotation_matrix.T


def about_origin(mass: float, com: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """Inertia about the body frame's origin: I_c + m (|c|² 1 − c cᵀ)."""
    return inertia + mass * (float(com @ com) * np.eye(3) - np.outer(com, com))


def test_a_payload_merges_into_the_sites_body_by_the_parallel_axis_theorem() -> None:
    model = mujoco.MjModel.from_xml_string(TILTED)
    body = model.body("link").id
    assert not np.allclose(model.body_iquat[body], [1, 0, 0, 0]), "the test needs a tilted inertia"
    assert_close(inertia_of(model, body), TILTED_INERTIA, "the XML's inertia as MuJoCo keeps it")
    payload = 0.7
    loaded = with_payload(model, payload, site="tool")
    total = TILTED_MASS + payload
    com = (TILTED_MASS * TILTED_COM + payload * TOOL) / total
    assert loaded.body_mass[body] == pytest.approx(total, rel=1e-12)
    assert_close(loaded.body_ipos[body], com, "centre of mass")
    # About the body origin inertias simply add: the body's plus the point's m_p (|p|² 1 − p pᵀ).
    expected = about_origin(TILTED_MASS, TILTED_COM, TILTED_INERTIA) + about_origin(
        payload, TOOL, np.zeros((3, 3))
    )
    assert_close(about_origin(total, com, inertia_of(loaded, body)), expected, "inertia")
    assert np.all(loaded.body_inertia[body] > 0)
    assert loaded.body_subtreemass[0] == pytest.approx(total), "derived constants follow"


def test_with_payload_rejects_a_negative_mass_an_unknown_site_and_a_fixed_body() -> None:
    model = mujoco.MjModel.from_xml_string(TILTED)
    with pytest.raises(LabError, match="payload_kg must be a finite mass >= 0 kg, got -1.0"):
        with_payload(model, -1.0, site="tool")
    with pytest.raises(LabError, match="no site 'hand'"):
        with_payload(model, 1.0, site="hand")
    with pytest.raises(LabError, match="site 'fixed' is on a body fixed to the world"):
        with_payload(model, 1.0, site="fixed")
    # A hinge right under the world with a diagonal inertia at its origin is 'simple' in MuJoCo:
    # its inertia matrix row is frozen as a diagonal, so a payload cannot be merged afterwards.
    simple = mujoco.MjModel.from_xml_string(
        TILTED.replace(
            'pos="0.1 -0.05 0.2" mass="2.0" fullinertia="0.05 0.04 0.03 0.01 -0.005 0.008"',
            'pos="0 0 0" mass="2.0" diaginertia="0.05 0.04 0.03"',
        )
    )
    assert simple.body_simple[simple.body("link").id]
    with pytest.raises(LabError, match="body 'link', which MuJoCo compiled as 'simple'"):
        with_payload(simple, 1.0, site="tool")


def welded_point_mass(arm: str, payload_kg: float) -> mujoco.MjModel:
    """The arm with the payload as a separate massive body welded at site "ee" (MjSpec)."""
    spec = mujoco.MjSpec.from_file(str(asset_path(arm)))
    site = spec.site("ee")
    parent = site.parent
    parent.add_body(
        name="payload_point",
        pos=np.array(site.pos),
        ipos=[0.0, 0.0, 0.0],
        mass=payload_kg,
        inertia=[0.0, 0.0, 0.0],
        explicitinertial=True,
    )
    return spec.compile()


@pytest.mark.parametrize("arm", ARMS)
def test_a_merged_payload_has_the_dynamics_of_a_point_mass_at_the_site(arm: str) -> None:
    model, payload = load_model(arm), 1.3
    loaded = RigidBodyDynamics(with_payload(model, payload))
    welded = RigidBodyDynamics(welded_point_mass(arm, payload))
    nominal = RigidBodyDynamics(model)
    data = mujoco.MjData(model)
    jacobian = np.zeros((3, model.nv))
    for q, qd, qdd in random_states(model, count=3, seed=6):
        for dynamics in (loaded, welded, nominal):
            dynamics.update(q, qd)
        # The same as MuJoCo's own body welded at the site …
        assert_close(loaded.mass_matrix, welded.mass_matrix, "M against a welded body")
        assert_close(loaded.inverse_dynamics_nm(qdd), welded.inverse_dynamics_nm(qdd), "τ")
        # … and the closed form of a point mass: ΔM = m Jᵀ J, Δg = Jᵀ (m g ẑ).
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        mujoco.mj_jacSite(model, data, jacobian, None, model.site("ee").id)
        assert_close(
            loaded.mass_matrix - nominal.mass_matrix, payload * jacobian.T @ jacobian, "ΔM"
        )
        assert_close(
            loaded.gravity_nm - nominal.gravity_nm,
            jacobian.T @ np.array([0.0, 0.0, payload * G]),
            "Δg",
        )
