"""Cross-check of the shipped URDF against the paper's model (eq. 101) with Pinocchio.

Pinocchio works in joint coordinates theta (URDF), the model in absolute link angles
q = T theta, T = [[1, 0], [1, 1]]. T is constant, so the kinetic energy gives M_theta = T^T M T,
the generalized forces transform with T^T, and T^T D = I maps the joint torques U unchanged:
    M_theta theta'' + T^T (H q' + G) = U.
"""

import math

import numpy as np
import pinocchio as pin
import pytest

from planar_arm_sim.arm.model import ArmModel, JOINT_NAMES, JOINT_TO_LINK, LINK_TO_JOINT
from planar_arm_sim.core.presets import share_dir

T = JOINT_TO_LINK
T_INV = LINK_TO_JOINT
# Both sides are double precision closed forms: agreement to ~1e-14 is expected.
RTOL = 1e-10
N_STATES = 200


@pytest.fixture(scope='module')
def pin_model() -> pin.Model:
    return pin.buildModelFromUrdf(str(share_dir() / 'urdf' / 'planar_arm.urdf'))


@pytest.fixture(scope='module')
def states() -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(theta, dtheta, U): angles over several turns, fast motion, large torques."""
    rng = np.random.default_rng(20240611)
    return [(rng.uniform(-6 * math.pi, 6 * math.pi, 2), rng.uniform(-10.0, 10.0, 2),
             rng.uniform(-50.0, 50.0, 2)) for _ in range(N_STATES)]


def configuration(model: pin.Model, theta: np.ndarray) -> np.ndarray:
    """Pinocchio's q for joint angles theta: a continuous joint stores (cos, sin), nq = 2."""
    x = pin.neutral(model)
    for name, angle in zip(JOINT_NAMES, theta):
        joint = model.joints[model.getJointId(name)]
        assert joint.nq == 2 and joint.nv == 1
        x[joint.idx_q:joint.idx_q + 2] = math.cos(angle), math.sin(angle)
    return x


def velocity_vector(model: pin.Model, values: np.ndarray) -> np.ndarray:
    v = np.zeros(model.nv)
    for name, value in zip(JOINT_NAMES, values):
        v[model.joints[model.getJointId(name)].idx_v] = value
    return v


def frame_xz(model: pin.Model, data: pin.Data, name: str) -> np.ndarray:
    p = data.oMf[model.getFrameId(name)].translation
    # The arm is planar in x-z: y must stay exactly 0.
    assert abs(p[1]) < 1e-15
    return np.array([p[0], p[2]])


def relative_errors(arm: ArmModel, model: pin.Model, states) -> dict[str, float]:
    """Worst error of each quantity over the states, relative to the size of the reference."""
    data = model.createData()
    worst = dict.fromkeys(('inertia', 'gravity', 'nle', 'aba', 'elbow', 'tip'), 0.0)

    def record(key: str, actual: np.ndarray, expected: np.ndarray) -> None:
        err = np.max(np.abs(actual - expected)) / max(1.0, np.max(np.abs(expected)))
        worst[key] = max(worst[key], float(err))

    for theta, dtheta, u in states:
        x, v, tau = configuration(model, theta), velocity_vector(model, dtheta), u
        q, dq = T @ theta, T @ dtheta
        # crba fills the upper triangle only.
        m_pin = pin.crba(model, data, x)
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T
        record('inertia', m_pin, T.T @ arm.inertia(q) @ T)
        record('gravity', pin.computeGeneralizedGravity(model, data, x), T.T @ arm.gravity(q))
        record('nle', pin.nonLinearEffects(model, data, x, v),
               T.T @ (arm.coriolis(q, dq) @ dq + arm.gravity(q)))
        record('aba', pin.aba(model, data, x, v, tau), T_INV @ arm.forward_dynamics(q, dq, u))
        pin.framesForwardKinematics(model, data, x)
        record('elbow', frame_xz(model, data, 'link2'), arm.elbow(q))
        record('tip', frame_xz(model, data, 'tip'), arm.tip(q))
    return worst


def test_urdf_structure(pin_model):
    assert pin_model.name == 'planar_arm'
    assert list(pin_model.names)[1:] == list(JOINT_NAMES)
    assert pin_model.nv == 2 and pin_model.nq == 4
    np.testing.assert_array_equal(pin_model.gravity.linear, [0.0, 0.0, -9.81])
    for name in ('link1', 'link2', 'tip'):
        assert pin_model.existFrame(name)


def test_link_inertias_physically_valid(pin_model):
    for name in JOINT_NAMES:
        inertia = pin_model.inertias[pin_model.getJointId(name)]
        assert inertia.mass > 0
        ixx, iyy, izz = np.linalg.eigvalsh(inertia.inertia)
        assert min(ixx, iyy, izz) > 0
        # Principal moments of a real body satisfy the triangle inequality.
        assert ixx + iyy >= izz and iyy + izz >= ixx and ixx + izz >= iyy


def test_urdf_matches_model(pin_model, states):
    worst = relative_errors(ArmModel(), pin_model, states)
    assert all(err < RTOL for err in worst.values()), worst


@pytest.mark.parametrize('wrong, detected, unaffected', [
    # I1 enters only M: the inertia and forward dynamics must flag it.
    ({'I1': 0.03}, {'inertia', 'aba'}, {'gravity', 'nle', 'elbow', 'tip'}),
    # a2 enters M, H (via c) and G, not the kinematics.
    ({'a2': 0.26}, {'inertia', 'gravity', 'nle', 'aba'}, {'elbow', 'tip'}),
    # l2 enters only the tip position.
    ({'l2': 0.45}, {'tip'}, {'inertia', 'gravity', 'nle', 'aba', 'elbow'}),
])
def test_wrong_model_is_detected(pin_model, states, wrong, detected, unaffected):
    worst = relative_errors(ArmModel(**wrong), pin_model, states)
    # Far above the tolerance, not marginally: the check has power.
    assert all(worst[key] > 1e4 * RTOL for key in detected), worst
    assert all(worst[key] < RTOL for key in unaffected), worst


def test_every_moving_link_declares_its_inertia(pin_model):
    # A link without <inertial> gets a default mass (1 kg in PyBullet): only the fixed root may
    # omit it. The tip's inertial is negligible: Pinocchio's total mass is Table 1's m1 + m2.
    import xml.etree.ElementTree as ET
    root = ET.parse(share_dir() / 'urdf' / 'planar_arm.urdf').getroot()
    # the robot's own joints and links (the <ros2_control> block has <joint>s of its own)
    children = {j.find('child').get('link') for j in root.findall('joint')}
    links = {link.get('name'): link for link in root.findall('link')}
    assert set(links) - children == {'base_link'}
    for name in children:
        inertial = links[name].find('inertial')
        assert inertial is not None, f'{name} has no <inertial>'
        assert float(inertial.find('mass').get('value')) > 0
    tip_mass = float(links['tip'].find('inertial/mass').get('value'))
    assert 0 < tip_mass <= 1e-12
    data = pin_model.createData()
    total = pin.computeTotalMass(pin_model, data)
    arm = ArmModel()
    assert abs(total - (arm.m1 + arm.m2)) <= 1e-11
