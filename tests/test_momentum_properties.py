"""Energy and momentum laws for every state (hypothesis): the symbolic chain of
cobra_drake.analysis.energy and the maps of analysis.momentum against Drake's own numeric
plant, at random joint angles, head poses and velocities. Two independent computations:
the chain does its own kinematics and energy from each link's mass, CoM, inertia and joint
frame; Drake uses its multibody algorithms on the same parsed SDF."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydrake.common.eigen_geometry import Quaternion

from cobra_drake.analysis import momentum

LAWS = settings(
    max_examples=30,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
unit = st.floats(-1.0, 1.0, allow_nan=False)
rates = st.lists(st.floats(-6.0, 6.0, allow_nan=False), min_size=17, max_size=17)
quaternions = st.lists(unit, min_size=4, max_size=4).filter(lambda x: np.linalg.norm(x) > 0.1)
fractions = st.lists(unit, min_size=11, max_size=11)  # of the joint limit


def state(cobra, fraction, quat, position, v):
    limit = np.radians(cobra.model.joint_limit_deg)
    R = Quaternion(np.asarray(quat) / np.linalg.norm(quat)).rotation()
    return cobra.context_at(limit * np.asarray(fraction), R, position, np.asarray(v))


def close(a, b, scale):
    """|a - b| within 1e-10 of the quantity's own size (or 1e-12 absolute)."""
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * scale + 1e-12)


@LAWS
@given(
    fraction=fractions, quat=quaternions, position=st.lists(unit, min_size=3, max_size=3), v=rates
)
def test_chain_energy_com_and_momentum_equal_drakes_for_every_state(
    cobra, chain, fraction, quat, position, v
):
    """K (and 1/2 v^T M v), the CoM, its velocity, sigma_cm, the linear momentum m v_cm
    as dK/dv_cm, and dK/dw = sigma_cm in CoM coordinates: chain against Drake."""
    plant = cobra.plant
    context = state(cobra, fraction, quat, position, v)
    q, v = plant.GetPositions(context), plant.GetVelocities(context)
    m = cobra.data.total_mass
    K = plant.CalcKineticEnergy(context)
    v_cm = plant.CalcCenterOfMassTranslationalVelocityInWorld(context)
    sigma = momentum.sigma_cm(plant, context)
    drake = chain.drake(q, v)
    close(drake["K"], K, K)
    close(0.5 * v @ plant.CalcMassMatrix(context) @ v, K, K)
    close(drake["com"], plant.CalcCenterOfMassPositionInWorld(context), 1.0)
    close(drake["v_cm"], v_cm, np.linalg.norm(v))
    close(drake["sigma_cm"], sigma, np.linalg.norm(sigma))
    # the Upsilon are measured from the CoM: their mass-weighted sums vanish
    close(drake["sum_m_upsilon"], 0.0, m)
    close(drake["sum_m_upsilon_dot"], 0.0, m * np.linalg.norm(v))
    nu = np.concatenate([v[:3], v_cm, v[6:]])
    com = chain.com(q, nu)
    close(com["K"], K, K)
    close(com["dK_domega"], sigma, np.linalg.norm(sigma))
    close(com["dK_dlinear"], m * v_cm, m * np.linalg.norm(v_cm))
    # Koenig: K = 1/2 m v_cm^2 + the energy of the motion about the CoM (>= 0)
    assert K - 0.5 * m * v_cm @ v_cm >= -1e-12 * K


@LAWS
@given(fraction=fractions, quat=quaternions, v=rates)
def test_com_coordinates_keep_the_energy_and_free_the_momentum(cobra, fraction, quat, v):
    """v = T nu maps nu = (w, v_cm, qdot) to Drake's v (checked through Drake's own CoM
    velocity), and M_nu = T^T M T gives the same K; sigma_cm is unchanged by a uniform
    velocity added to the whole robot (a Galilean boost), K grows by m v0.v_cm + m v0^2/2."""
    plant = cobra.plant
    context = state(cobra, fraction, quat, (0.0, 0.0, 0.0), v)
    v = plant.GetVelocities(context)
    K = plant.CalcKineticEnergy(context)
    m = cobra.data.total_mass
    v_cm = plant.CalcCenterOfMassTranslationalVelocityInWorld(context)
    nu = np.concatenate([v[:3], v_cm, v[6:]])
    close(momentum.com_coordinates(plant, context) @ nu, v, np.linalg.norm(v))
    M_nu = momentum.mass_matrix_in_com_coordinates(plant, context)
    close(0.5 * nu @ M_nu @ nu, K, K)
    close(M_nu[3:6, 3:6], m * np.eye(3), m)  # the CoM velocity decouples: m I
    close(M_nu[3:6, :3], 0.0, m)
    sigma = momentum.sigma_cm(plant, context)
    boost = np.array([0.7, -1.3, 0.4])
    v2 = v.copy()
    v2[3:6] += boost
    plant.SetVelocities(context, v2)
    close(momentum.sigma_cm(plant, context), sigma, np.linalg.norm(sigma))
    K2 = plant.CalcKineticEnergy(context)
    close(K2, K + m * boost @ v_cm + 0.5 * m * boost @ boost, K2)


@LAWS
@given(fraction=fractions, quat=quaternions, w=st.lists(unit, min_size=3, max_size=3))
def test_a_rigidly_spinning_loop_has_sigma_equal_to_its_locked_inertia_times_w(
    cobra, fraction, quat, w
):
    """Joints still and the CoM at rest, the robot is one rigid body: sigma_cm = I w and
    K = 1/2 w.I w, with I Drake's composite inertia (analysis.momentum.locked_inertia)."""
    plant = cobra.plant
    context = state(cobra, fraction, quat, (0.0, 0.0, 0.0), np.zeros(17))
    w = 4.0 * np.asarray(w)
    v = np.zeros(17)
    v[:3] = w
    # the head origin moves so the CoM stays at rest: v_Ho = w x (p_Ho - p_cm)
    p_cm = plant.CalcCenterOfMassPositionInWorld(context)
    p_Ho = plant.GetPositions(context)[4:7]
    v[3:6] = np.cross(w, p_Ho - p_cm)
    plant.SetVelocities(context, v)
    I = momentum.locked_inertia(plant, context, cobra.bodies)
    sigma = momentum.sigma_cm(plant, context)
    close(plant.CalcCenterOfMassTranslationalVelocityInWorld(context), 0.0, 1.0)
    close(sigma, I @ w, np.linalg.norm(I @ w))
    K = plant.CalcKineticEnergy(context)
    close(0.5 * w @ I @ w, K, K)
    assert np.all(np.linalg.eigvalsh(I) > 0)  # a real inertia


@LAWS
@given(rpy=st.lists(st.floats(-1.4, 1.4), min_size=3, max_size=3))
def test_euler_rate_map_turns_rpy_rates_into_drakes_angular_velocity(rpy):
    """w_W = E(q) (roll', pitch', yaw') for R = Rz Ry Rx: checked by differentiating
    Drake's RollPitchYaw rotation matrix numerically, R' R^T = [w]x."""
    from pydrake.math import RollPitchYaw

    rpy = np.asarray(rpy)
    rates = np.array([0.3, -0.8, 1.1])
    h = 1e-6
    R = lambda a: RollPitchYaw(a).ToRotationMatrix().matrix()  # noqa: E731
    Rdot = (R(rpy + h * rates) - R(rpy - h * rates)) / (2 * h)
    W = Rdot @ R(rpy).T
    w = np.array([W[2, 1], W[0, 2], W[1, 0]])
    np.testing.assert_allclose(momentum.euler_rate_map(*rpy) @ rates, w, atol=1e-8)
