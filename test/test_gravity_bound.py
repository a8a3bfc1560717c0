"""The certified bound of k_g = max_q ||dG/dq||_2 (controllers/gravity_bound.py).

Chains are built with Pinocchio from URDF text generated here (a planar n-link arm and a
6-dof spatial arm with offset CoMs, a tilted base and an oblique axis), so the bound is checked
against an independent implementation of the dynamics: it must hold above every sampled value,
and the third-derivative bounds it rests on must hold against differences of dG/dq.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
import re

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import minimize

from planar_arm_sim.arm.model import ArmModel, JOINT_TO_LINK, LINK_TO_JOINT
from planar_arm_sim.arm.paper import K_G
from planar_arm_sim.controllers import gravity_bound as gb
from planar_arm_sim.controllers.conditions import gravity_lipschitz
from planar_arm_sim.core.presets import share_dir
from planar_arm_sim.errors import ModelError

DOC = Path(__file__).resolve().parent.parent / 'docs' / 'gravity_bound.md'
# Entrywise slack for rounding in Pinocchio's dG/dq (values of order 10 N m/rad).
ROUND = 1e-9


def chain_urdf(joints: list[dict]) -> str:
    """URDF of a serial chain: per joint its type, origin, rpy, axis and its link's mass, com."""
    parts = ['<robot name="chain">', '<link name="link0"/>']
    for i, j in enumerate(joints, start=1):
        def text(v):
            return ' '.join(str(x) for x in v)
        limit = ('<limit lower="-3" upper="3" effort="10" velocity="10"/>'
                 if j['type'] == 'revolute' else '')
        parts.append(
            f'<link name="link{i}"><inertial><origin xyz="{text(j["com"])}"/>'
            f'<mass value="{j["mass"]}"/>'
            '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
            f'</link><joint name="joint{i}" type="{j["type"]}"><parent link="link{i - 1}"/>'
            f'<child link="link{i}"/><origin xyz="{text(j["origin"])}" '
            f'rpy="{text(j.get("rpy", (0, 0, 0)))}"/><axis xyz="{text(j["axis"])}"/>{limit}'
            '</joint>')
    return '\n'.join(parts + ['</robot>'])


def planar_urdf(masses, lengths, coms) -> str:
    """Return an n-link arm in the x-z plane: joints about y, CoM i at coms[i] along link i."""
    joints, previous = [], 0.0
    for i, (mass, length, com) in enumerate(zip(masses, lengths, coms)):
        joints.append(dict(type='continuous' if i % 2 else 'revolute', origin=(previous, 0, 0),
                           axis=(0, 1, 0), mass=mass, com=(com, 0, 0)))
        previous = length
    return chain_urdf(joints)


THREE_LINK = planar_urdf(masses=(2.0, 1.5, 1.0), lengths=(0.5, 0.4, 0.3), coms=(0.25, 0.2, 0.15))
SIX_DOF = chain_urdf([
    dict(type='continuous', origin=(0, 0, 0.1), rpy=(0.1, 0, 0), axis=(0, 0, 1), mass=3.0,
         com=(0.02, 0.01, 0.1)),
    dict(type='revolute', origin=(0.05, 0, 0.2), axis=(0, 1, 0), mass=2.5, com=(0.2, 0.03, 0)),
    dict(type='revolute', origin=(0.4, 0, 0), rpy=(0, 0, 0.3), axis=(0, 1, 0), mass=1.5,
         com=(0.15, 0, 0.02)),
    dict(type='revolute', origin=(0.3, 0, 0.03), axis=(1, 0, 0), mass=0.8, com=(0.05, 0.02, 0)),
    dict(type='continuous', origin=(0.1, 0, 0), axis=(0, 0.6, 0.8), mass=0.5,
         com=(0.03, 0, 0.01)),
    dict(type='revolute', origin=(0.05, 0, 0), axis=(1, 0, 0), mass=0.3, com=(0.02, 0, 0.04)),
])


class Arm:
    """A Pinocchio model, its chain, third-derivative bounds and theta -> dG/dtheta."""

    def __init__(self, xml: str) -> None:
        self.model = pin.buildModelFromXML(xml)
        self.chain = gb.chain_from_pinocchio(self.model)
        self.t = gb.third_derivative_bounds(self.chain)
        self.jac = gb.pinocchio_gravity_jacobian(self.model)
        self.d3 = gb.pinocchio_gravity_third_derivatives(self.model)
        self.q4 = gb.fourth_derivative_bounds(self.chain)
        self.n = self.chain.n

    def norms(self, thetas: np.ndarray) -> np.ndarray:
        return np.linalg.norm(np.array([self.jac(th) for th in thetas]), 2, axis=(1, 2))


@pytest.fixture(scope='module')
def three_link() -> Arm:
    return Arm(THREE_LINK)


@pytest.fixture(scope='module')
def six_dof() -> Arm:
    return Arm(SIX_DOF)


def sampled_max(arm: Arm, samples: int, seed: int, grid: int = 0) -> float:
    """Max of ||dG/dq||_2 over random angles (and a grid), polished by local ascent."""
    rng = np.random.default_rng(seed)
    thetas = rng.uniform(-math.pi, math.pi, (samples, arm.n))
    if grid:
        axis = np.linspace(-math.pi, math.pi, grid)
        thetas = np.vstack([thetas, np.array(list(itertools.product(axis, repeat=arm.n)))])
    values = arm.norms(thetas)
    best = float(values.max())
    for start in thetas[np.argsort(values)[-3:]]:
        result = minimize(lambda th: -arm.norms([th])[0], start, method='Nelder-Mead',
                          options={'xatol': 1e-10, 'fatol': 1e-12, 'maxiter': 4000})
        best = max(best, -float(result.fun))
    return best


# --- the paper's arm ---------------------------------------------------------------------------

def joint_angle_jacobian(arm: ArmModel):
    """Return theta -> dG/dtheta = T^T dG/dq T, q = T theta (contract §1, §5)."""
    t = JOINT_TO_LINK
    return lambda theta: t.T @ arm.gravity_jacobian(t @ theta) @ t


def joint_angle_k_g(arm: ArmModel) -> float:
    """k_g in joint angles, exactly: dG/dq = diag(a, b), |a| <= g1, |b| <= g2, (a, b) free.

    ||T^T diag(a, b) T||_2 is convex in (a, b), so its max is at a corner of that box.
    """
    t = JOINT_TO_LINK
    return max(float(np.linalg.norm(t.T @ np.diag([s1 * arm.g1, s2 * arm.g2]) @ t, 2))
               for s1, s2 in itertools.product((-1, 1), repeat=2))


def test_the_paper_arm_in_link_angles_brackets_its_exact_k_g():
    arm = ArmModel()
    t = gb.change_coordinates(gb.third_derivative_bounds(gb.paper_arm_chain(arm)),
                              LINK_TO_JOINT)
    result = gb.gravity_jacobian_bound(arm.gravity_jacobian, t)
    assert gravity_lipschitz(arm).value == pytest.approx(K_G, abs=1e-12)
    assert result.upper >= K_G - 1e-12
    assert result.lower <= K_G
    assert result.reached and result.gap <= 0.05
    assert result.lower == pytest.approx(np.linalg.norm(arm.gravity_jacobian(
        np.array(result.argmax)), 2), rel=1e-15)


def test_the_paper_arm_in_joint_angles_has_another_k_g_and_the_doc_states_it():
    arm = ArmModel()
    exact_value = joint_angle_k_g(arm)
    result = gb.gravity_jacobian_bound(joint_angle_jacobian(arm),
                                       gb.third_derivative_bounds(gb.paper_arm_chain(arm)))
    assert result.lower <= exact_value <= result.upper and result.reached
    # The shipped URDF, through Pinocchio, is the same chain in the same coordinates.
    urdf = Arm((share_dir() / 'urdf' / 'planar_arm.urdf').read_text())
    np.testing.assert_allclose(urdf.t, gb.third_derivative_bounds(gb.paper_arm_chain(arm)),
                               rtol=1e-9)  # the URDF writes its numbers rounded
    from_urdf = gb.gravity_jacobian_bound(urdf.jac, urdf.t)
    assert from_urdf.lower <= exact_value * (1 + 1e-12) and from_urdf.upper >= exact_value
    assert exact_value > K_G * 1.2  # not coordinate-free: a different number
    stated = re.search(r'relative joint angles[^*]*\*\*(\d+\.\d{4})\*\*', DOC.read_text())
    assert stated, 'docs/gravity_bound.md must state k_g in joint angles as **x.xxxx**'
    assert float(stated.group(1)) == round(exact_value, 4)
    assert f'**{K_G}**' in DOC.read_text()


# --- generated chains --------------------------------------------------------------------------

def test_three_link_bound_holds_over_dense_sampling_within_the_gap(three_link):
    result = gb.gravity_jacobian_bound(three_link.jac, three_link.t)
    reference = sampled_max(three_link, 200_000, seed=3, grid=41)
    assert result.upper >= reference
    assert result.lower <= reference * (1 + 1e-9)
    assert result.lower == pytest.approx(three_link.norms([result.argmax])[0], rel=1e-12)
    assert result.reached and result.gap <= 0.05
    assert result.evaluations <= 20_000


def difference_ratio(f, amplitudes: np.ndarray, n: int, seed: int, scales, per_scale: int,
                     floor: float = ROUND) -> float:
    """Check |f(q + d) - f(q)| <= amplitudes @ |d| at random q, d; return the worst ratio.

    The last axis of ``amplitudes`` is the one the step's direction sums over; ``floor`` absorbs
    rounding. A ratio near 1 somewhere says the bound is not vacuous.
    """
    rng = np.random.default_rng(seed)
    worst = 0.0
    for scale in scales:
        for _ in range(per_scale):
            theta = rng.uniform(-math.pi, math.pi, n)
            delta = rng.uniform(-scale, scale, n)
            change = np.abs(f(theta + delta) - f(theta))
            bound = amplitudes @ np.abs(delta)
            assert (change <= bound * (1 + 1e-9) + floor).all(), (theta, delta)
            worst = max(worst, float((change / np.maximum(bound, 1e-300)).max()))
    return worst


@pytest.mark.parametrize('name', ['three_link', 'six_dof'])
def test_third_derivative_bounds_hold_against_differences_of_the_jacobian(name, request):
    arm = request.getfixturevalue(name)
    worst = difference_ratio(arm.jac, arm.t, arm.n, 11, (1e-4, 1e-2, 0.3, math.pi), 300)
    assert 0.3 < worst <= 1 + 1e-6  # not vacuous: some difference comes near its bound


def test_the_planar_bound_is_attained_by_the_stretched_arm(three_link):
    # Stretched along x, joint 1's third derivative is |g| sum_i m_i |p_i - o_1|: the bound.
    step = 1e-4
    e = np.eye(three_link.n)[0] * step
    derivative = (three_link.jac(e) - three_link.jac(-e)) / (2 * step)
    assert abs(derivative[0, 0]) == pytest.approx(three_link.t[0, 0, 0], rel=1e-6)


def test_six_dof_bound_holds_over_sampling_and_says_whether_the_target_was_reached(six_dof):
    budget = 6000
    result = gb.gravity_jacobian_bound(six_dof.jac, six_dof.t, max_evaluations=budget)
    reference = sampled_max(six_dof, 20_000, seed=6)
    assert result.upper >= reference and result.upper >= result.lower
    assert result.evaluations <= budget
    assert result.reached == (result.gap <= result.target_gap)
    assert math.isfinite(result.gap) and result.gap == result.upper / result.lower - 1
    # The base axis is tilted 0.1 rad from vertical: gravity's lever on it is |g| sin 0.1.
    axis = np.array(six_dof.chain.root_axes[0])
    assert np.linalg.norm(np.cross(six_dof.chain.gravity, axis)) == pytest.approx(
        9.81 * math.sin(0.1), rel=1e-9)


# --- the second-order bound --------------------------------------------------------------------

def central_difference(f, theta: np.ndarray, step: float) -> np.ndarray:
    """Stack of (f(theta + h e_l) - f(theta - h e_l)) / 2h along a new last axis."""
    return np.stack([(f(theta + step * e) - f(theta - step * e)) / (2 * step)
                     for e in np.eye(len(theta))], axis=-1)


@pytest.mark.parametrize('name', ['three_link', 'six_dof'])
def test_the_exact_third_derivatives_match_differences_of_the_jacobian(name, request):
    arm = request.getfixturevalue(name)
    rng = np.random.default_rng(5)
    for _ in range(20):
        theta = rng.uniform(-math.pi, math.pi, arm.n)
        exact_value = arm.d3(theta)
        np.testing.assert_allclose(exact_value, central_difference(arm.jac, theta, 1e-5),
                                   atol=1e-8)  # central differences: error ~ h^2 |d5V|
        np.testing.assert_array_equal(exact_value, exact_value.transpose(1, 0, 2))
        np.testing.assert_allclose(exact_value, exact_value.transpose(2, 1, 0), atol=1e-12)


@pytest.mark.parametrize('name', ['three_link', 'six_dof'])
def test_fourth_derivative_bounds_hold_against_differences_of_the_third(name, request):
    arm = request.getfixturevalue(name)
    worst = difference_ratio(arm.d3, arm.q4, arm.n, 12, (1e-4, 1e-2, 0.3, math.pi), 150)
    assert 0.3 < worst <= 1 + 1e-6


def test_three_link_second_order_bound_holds_and_needs_fewer_evaluations(three_link):
    first = gb.gravity_jacobian_bound(three_link.jac, three_link.t)
    second = gb.gravity_jacobian_bound(three_link.jac, three_link.t,
                                       third_derivatives=three_link.d3,
                                       fourth_amplitudes=three_link.q4)
    reference = sampled_max(three_link, 50_000, seed=4, grid=25)
    assert second.order == 2 and first.order == 1
    assert second.reached and second.upper >= reference
    assert second.lower <= reference * (1 + 1e-9)
    assert second.evaluations * 3 < first.evaluations


def test_six_dof_second_order_closes_more_of_the_gap_at_equal_budget(six_dof):
    budget = 1500
    first = gb.gravity_jacobian_bound(six_dof.jac, six_dof.t, max_evaluations=budget)
    second = gb.gravity_jacobian_bound(six_dof.jac, six_dof.t, max_evaluations=budget,
                                       third_derivatives=six_dof.d3,
                                       fourth_amplitudes=six_dof.q4)
    reference = sampled_max(six_dof, 5_000, seed=7)
    assert second.upper >= reference and first.upper >= reference
    assert second.evaluations <= budget
    # Measured at this budget: first order 0.52, second order 0.41 (docs/gravity_bound.md).
    assert second.gap < first.gap - 0.05, (first.gap, second.gap)
    again = gb.gravity_jacobian_bound(six_dof.jac, six_dof.t, max_evaluations=budget,
                                      third_derivatives=six_dof.d3,
                                      fourth_amplitudes=six_dof.q4)
    assert again == second


def test_the_second_order_bound_needs_both_inputs(three_link):
    with pytest.raises(ModelError, match='needs both third_derivatives and fourth_amplitudes'):
        gb.gravity_jacobian_bound(three_link.jac, three_link.t, third_derivatives=three_link.d3)
    with pytest.raises(ModelError, match=r'fourth-derivative bounds must be \(n, n, n, n\)'):
        gb.gravity_jacobian_bound(three_link.jac, three_link.t, third_derivatives=three_link.d3,
                                  fourth_amplitudes=np.ones((3, 3, 3)))
    with pytest.raises(ModelError, match='fourth-derivative bounds must be finite and >= 0'):
        gb.gravity_jacobian_bound(three_link.jac, three_link.t, third_derivatives=three_link.d3,
                                  fourth_amplitudes=-np.ones((3, 3, 3, 3)))


# --- determinism, budget, bad input ------------------------------------------------------------

def test_the_result_depends_on_the_input_and_the_budget_only(three_link):
    first = gb.gravity_jacobian_bound(three_link.jac, three_link.t, max_evaluations=300)
    again = gb.gravity_jacobian_bound(Arm(THREE_LINK).jac, three_link.t, max_evaluations=300)
    assert first == again
    assert first.evaluations <= 300 and not first.reached
    full = gb.gravity_jacobian_bound(three_link.jac, three_link.t)
    assert full.reached and full.lower <= full.upper <= first.upper
    assert first.upper >= full.lower


def test_a_scalar_bound_and_a_box():
    arm = ArmModel()
    scalar = float(gb.change_coordinates(gb.third_derivative_bounds(
        gb.paper_arm_chain(arm)), LINK_TO_JOINT).max())
    box = ((0.0, 0.0), (1.0, 1.0))  # |sin| peaks at 1 rad inside this box
    result = gb.gravity_jacobian_bound(arm.gravity_jacobian, scalar, box=box)
    assert result.box == box and result.reached
    assert result.lower <= arm.g1 * math.sin(1.0) <= result.upper


@pytest.mark.parametrize('kwargs, message', [
    (dict(amplitudes=-1.0, box=((0, 0), (1, 1))), '>= 0'),
    (dict(amplitudes=np.full((2, 2, 2), math.nan)), 'finite'),
    (dict(amplitudes=np.ones((2, 2))), r'\(n, n, n\)'),
    (dict(target_gap=math.nan), 'target_gap must be finite and > 0; got nan'),
    (dict(target_gap=0), 'target_gap must be finite and > 0; got 0'),
    (dict(max_evaluations=0), 'max_evaluations must be an integer >= 1; got 0'),
    (dict(box=((0, 1), (1, 0))), 'coordinate 1 has high 0 < low 1'),
    (dict(box=((0, 0), (1, math.inf))), 'finite'),
])
def test_bad_input_is_refused_naming_the_value(kwargs, message):
    arm = ArmModel()
    args = dict(amplitudes=np.ones((2, 2, 2)))
    args.update(kwargs)
    with pytest.raises(ModelError, match=message):
        gb.gravity_jacobian_bound(arm.gravity_jacobian, **args)


def test_a_non_finite_jacobian_is_refused():
    with pytest.raises(ModelError, match='finite'):
        gb.gravity_jacobian_bound(lambda q: np.full((2, 2), math.nan), 1.0,
                                  box=((0, 0), (1, 1)))


def test_a_prismatic_joint_is_refused():
    xml = chain_urdf([dict(type='revolute', origin=(0, 0, 0), axis=(0, 1, 0), mass=1.0,
                           com=(0.1, 0, 0))]).replace('type="revolute"', 'type="prismatic"')
    with pytest.raises(ModelError, match="joint 'joint1' is JointModelP"):
        gb.chain_from_pinocchio(pin.buildModelFromXML(xml))
