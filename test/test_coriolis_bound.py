"""The certified bounds of k_c (eq. 94) for a revolute arm (controllers/coriolis_bound.py).

The Christoffel symbols come from Pinocchio (RNEA derivatives), the amplitudes from the chain's
geometry or from the exact trigonometric form of c; both are checked against differences of
Pinocchio's M(q), the paper's arm against eq. (101b) and its k_c = 0.5 (eq. 110).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from planar_arm_sim.arm.model import ArmModel, LINK_TO_JOINT
from planar_arm_sim.arm.paper import K_C
from planar_arm_sim.controllers import coriolis_bound as cb
from planar_arm_sim.controllers import gravity_bound as gb
from planar_arm_sim.controllers.numbers import N_DOF
from planar_arm_sim.core.presets import share_dir
from planar_arm_sim.errors import ModelError
from planar_arm_sim.limits import DEFAULT_VELOCITY_BOUND
from test.test_gravity_bound import difference_ratio, SIX_DOF, THREE_LINK


class Arm:
    """A Pinocchio model, its Christoffel symbols in joint angles and both amplitude bounds."""

    def __init__(self, xml: str) -> None:
        self.model = pin.buildModelFromXML(xml)
        self.data = self.model.createData()
        self.n = self.model.nv
        self.chain = gb.chain_from_pinocchio(self.model)
        self.christoffel = cb.pinocchio_christoffel(self.model)
        self.b = cb.inertia_second_derivative_bounds(self.chain,
                                                     cb.spins_from_pinocchio(self.model))
        self.geometric = cb.christoffel_derivative_bounds(self.b)

    def inertia(self, theta: np.ndarray) -> np.ndarray:
        return np.array(pin.crba(self.model, self.data, gb.configuration(self.model, theta)))


@pytest.fixture(scope='module')
def paper() -> Arm:
    return Arm((share_dir() / 'urdf' / 'planar_arm.urdf').read_text())


@pytest.fixture(scope='module')
def three_link() -> Arm:
    return Arm(THREE_LINK)


@pytest.fixture(scope='module')
def six_dof() -> Arm:
    return Arm(SIX_DOF)


def in_link_angles(arm: Arm):
    """Return q -> c_ijk in absolute link angles q (theta = LINK_TO_JOINT q, contract §5)."""
    return lambda q: gb.transform_tensor(arm.christoffel(LINK_TO_JOINT @ q), LINK_TO_JOINT)


def bilinear(c: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """C(q, x) y for rows of unit x, y: sum_jk c_ijk y_j x_k."""
    return np.einsum('ijk,pj,pk->pi', c, y, x)


def unit_rows(rng: np.random.Generator, count: int, n: int) -> np.ndarray:
    v = rng.normal(size=(count, n))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


# --- the paper's arm ---------------------------------------------------------------------------

def test_the_christoffel_symbols_give_the_papers_coriolis_matrix(paper):
    arm, c_at = ArmModel(), in_link_angles(paper)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, x, y = rng.uniform(-math.pi, math.pi, (3, N_DOF))
        # H(q, x) of eq. (101b) times y: the URDF rounds its numbers to ~1e-9.
        np.testing.assert_allclose(np.einsum('ijk,j,k->i', c_at(q), y, x),
                                   arm.coriolis(q, x) @ y, atol=1e-9)


def test_the_paper_arm_brackets_k_c_of_eq_94_and_the_bilinear_constant(paper):
    arm, c_at = ArmModel(), in_link_angles(paper)
    amplitudes = cb.christoffel_amplitudes(paper.christoffel, N_DOF, LINK_TO_JOINT)
    eq94 = cb.coriolis_bound(c_at, amplitudes, norm='eq94')
    assert eq94.lower <= K_C <= eq94.upper and eq94.reached
    # |H_12| = m2 l1 a2 |sin(q1 - q2)| |q2'|: n^2 m2 l1 a2 v, the paper's 0.5 (eq. 110).
    assert K_C == pytest.approx(N_DOF ** 2 * arm.c * DEFAULT_VELOCITY_BOUND, rel=1e-12)
    tight = cb.coriolis_bound(c_at, amplitudes, norm='bilinear')
    # ||H(q, x) y|| = m2 l1 a2 |sin(q1 - q2)| |(x2 y2, x1 y1)| <= m2 l1 a2 |x| |y|: attained.
    assert tight.lower <= arm.c * DEFAULT_VELOCITY_BOUND <= tight.upper and tight.reached
    assert tight.upper < K_C / 3  # eq. (94) is valid and four times larger than needed
    # The geometric amplitudes are certified too, only looser: a larger gap at equal budget.
    geometric = gb.change_coordinates(paper.geometric, LINK_TO_JOINT)
    assert (amplitudes <= geometric + 1e-9).all()
    loose = cb.coriolis_bound(c_at, geometric, norm='eq94', max_evaluations=eq94.evaluations)
    assert loose.lower <= K_C <= loose.upper and loose.gap > eq94.gap


def test_a_velocity_bound_scales_k_c(paper):
    c_at = in_link_angles(paper)
    amplitudes = cb.christoffel_amplitudes(paper.christoffel, N_DOF, LINK_TO_JOINT)
    one = cb.coriolis_bound(c_at, amplitudes, max_evaluations=500)
    three = cb.coriolis_bound(c_at, amplitudes, velocity_bound=3.0, max_evaluations=500)
    assert three.upper == pytest.approx(3 * one.upper, rel=1e-12)
    assert three.lower == pytest.approx(3 * one.lower, rel=1e-12)


# --- the amplitudes ----------------------------------------------------------------------------

@pytest.mark.parametrize('name', ['three_link', 'six_dof'])
def test_inertia_bounds_hold_against_second_differences_of_m(name, request):
    arm = request.getfixturevalue(name)
    rng = np.random.default_rng(8)
    worst, step = 0.0, 1e-3
    for _ in range(40):
        theta = rng.uniform(-math.pi, math.pi, arm.n)
        for k in range(arm.n):
            for m in range(k, arm.n):
                ek, em = np.eye(arm.n)[k] * step, np.eye(arm.n)[m] * step
                second = (arm.inertia(theta + ek + em) - arm.inertia(theta + ek - em)
                          - arm.inertia(theta - ek + em)
                          + arm.inertia(theta - ek - em)) / (4 * step ** 2)
                bound = arm.b[:, :, k, m]
                assert (np.abs(second) <= bound * (1 + 1e-6) + 1e-6).all(), (theta, k, m)
                worst = max(worst, float((np.abs(second) / np.maximum(bound, 1e-300)).max()))
    assert 0.3 < worst <= 1 + 1e-6  # not vacuous


@pytest.mark.parametrize('name', ['paper', 'three_link'])
def test_christoffel_amplitudes_hold_against_differences_and_below_the_geometric(name, request):
    arm = request.getfixturevalue(name)
    amplitudes = cb.christoffel_amplitudes(arm.christoffel, arm.n)
    assert (amplitudes <= arm.geometric + 1e-9).all()  # two proofs, one direction
    worst = difference_ratio(arm.christoffel, amplitudes, arm.n, 9, (1e-3, 0.3, math.pi), 100,
                             floor=1e-12)
    assert 0.3 < worst <= 1 + 1e-6


def test_the_christoffel_symbols_match_differences_of_m(three_link):
    rng = np.random.default_rng(10)
    for _ in range(10):
        theta = rng.uniform(-math.pi, math.pi, three_link.n)
        dm = np.stack([(three_link.inertia(theta + 1e-6 * e)
                        - three_link.inertia(theta - 1e-6 * e)) / 2e-6
                       for e in np.eye(three_link.n)], axis=-1)
        np.testing.assert_allclose(three_link.christoffel(theta), cb.christoffel(dm), atol=1e-8)


# --- a 3-link arm: the bounds against dense sampling -------------------------------------------

def test_three_link_bounds_hold_over_dense_sampling_of_the_inner_norm(three_link):
    amplitudes = cb.christoffel_amplitudes(three_link.christoffel, three_link.n)
    eq94 = cb.coriolis_bound(three_link.christoffel, amplitudes, norm='eq94')
    tight = cb.coriolis_bound(three_link.christoffel, amplitudes, norm='bilinear',
                              max_evaluations=3000)
    rng = np.random.default_rng(3)
    thetas = rng.uniform(-math.pi, math.pi, (1500, three_link.n))
    x, y = unit_rows(rng, 400, three_link.n), unit_rows(rng, 400, three_link.n)
    sampled, sampled94 = 0.0, 0.0
    for theta in thetas:
        c = three_link.christoffel(theta)
        sampled = max(sampled, float(np.linalg.norm(bilinear(c, x, y), axis=1).max()),
                      cb.bilinear_norm_bounds(c)[0])
        sampled94 = max(sampled94, cb.eq94_norm(c))
    n2 = three_link.n ** 2
    assert eq94.reached and eq94.lower <= eq94.upper
    assert eq94.upper >= n2 * sampled94 and eq94.lower >= n2 * sampled94 / (1 + eq94.gap)
    assert eq94.lower == pytest.approx(
        n2 * cb.eq94_norm(three_link.christoffel(np.array(eq94.argmax))), rel=1e-12)
    assert tight.upper >= sampled and tight.lower <= tight.upper
    assert tight.gap < 0.15, tight.gap  # measured: 0.061 at this budget
    assert tight.upper <= eq94.upper / three_link.n  # eq. (94) bounds it with n to spare


def test_the_inner_bounds_bracket_a_sampled_maximum(three_link):
    rng = np.random.default_rng(4)
    x, y = unit_rows(rng, 20_000, three_link.n), unit_rows(rng, 20_000, three_link.n)
    for theta in rng.uniform(-math.pi, math.pi, (20, three_link.n)):
        c = three_link.christoffel(theta)
        lower, upper = cb.bilinear_norm_bounds(c)
        sampled = float(np.linalg.norm(bilinear(c, x, y), axis=1).max())
        assert sampled <= upper * (1 + 1e-12) and lower <= upper
        assert lower >= sampled * (1 - 1e-9)  # the power iteration beats random vectors


# --- determinism, bad input --------------------------------------------------------------------

def test_the_result_depends_on_the_input_and_the_budget_only(three_link):
    amplitudes = cb.christoffel_amplitudes(three_link.christoffel, three_link.n)
    first = cb.coriolis_bound(three_link.christoffel, amplitudes, norm='bilinear',
                              max_evaluations=300)
    again = cb.coriolis_bound(Arm(THREE_LINK).christoffel, amplitudes, norm='bilinear',
                              max_evaluations=300)
    assert first == again and first.evaluations <= 300 and not first.reached


@pytest.mark.parametrize('kwargs, message', [
    (dict(norm='frobenius'), "norm must be one of eq94, bilinear; got 'frobenius'"),
    (dict(velocity_bound=-1.0), 'velocity_bound must be finite and > 0; got -1'),
    (dict(velocity_bound=math.inf), 'velocity_bound must be finite and > 0; got inf'),
    (dict(amplitudes=np.ones((2, 2, 2))), r'must be \(n, n, n, n\)'),
    (dict(amplitudes=-np.ones((2, 2, 2, 2))), 'finite and >= 0; got -1'),
    (dict(max_evaluations=0), 'max_evaluations must be an integer >= 1; got 0'),
    (dict(box=((0, 1), (1, 0))), 'coordinate 1 has high 0 < low 1'),
])
def test_bad_input_is_refused_naming_the_value(kwargs, message):
    args = dict(amplitudes=np.ones((2, 2, 2, 2)))
    args.update(kwargs)
    with pytest.raises(ModelError, match=message):
        cb.coriolis_bound(lambda q: np.zeros((2, 2, 2)), **args)


def test_bad_christoffel_values_spins_and_sizes_are_refused(three_link):
    with pytest.raises(ModelError, match='finite'):
        cb.coriolis_bound(lambda q: np.full((2, 2, 2), math.nan), np.ones((2, 2, 2, 2)))
    with pytest.raises(ModelError, match='spins: 2 entries for 3 joints'):
        cb.inertia_second_derivative_bounds(three_link.chain, (1.0, 1.0))
    with pytest.raises(ModelError, match='spin of link 1 must be finite and >= 0; got nan'):
        cb.inertia_second_derivative_bounds(three_link.chain, (1.0, math.nan, 1.0))
    with pytest.raises(ModelError, match=r'n must be an integer in \[1, 8\]'):
        cb.christoffel_amplitudes(three_link.christoffel, 0)
