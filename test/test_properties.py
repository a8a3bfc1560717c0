"""Property: symmetric gains the validator accepts make the simulated loop converge to q_d.

The strategy draws each gain matrix as R(theta) diag(lambda) R(theta)^T with eigenvalues in a
range per law, a random set-point and a random start anywhere on the torus. The ranges keep the
slowest closed-loop mode at or above about 0.86 1/s (the worst is underdamped: lambda(Kv) = -1
against the largest inertia, rate ~ 1 / (2 * 0.58)); a sweep of 1500 draws per law gave a
slowest linearized rate of 0.89-1.0 1/s, so 15 s shrinks any start error by e^-13.
Ranges, and why:
- Kp in [-40, -5] (pd_desired_gravity: [-40, -18], since (54a) only demands < -k_g = -12.26
  and stiffness Kp + k_g near -k_g makes the loop arbitrarily slow);
- Kv in [-6, -1] (computed_torque [-6, -2]: its decay rate is |Kv| / 2 when underdamped).
Stronger Kv than the range is not only slow: see test_zero_order_hold_limit.
"""

import math

from hypothesis import assume, given, HealthCheck, seed, settings, strategies as st
import numpy as np
import pytest

from planar_arm_sim.controllers.conditions import validate
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.arm.integrate import simulate, SimulationError
from planar_arm_sim.arm.model import ArmModel

PLANT = ArmModel()
DURATION = 15.0
TOL_DEG = 0.01
KP_RANGE = {'pd_gravity': (-40.0, -5.0), 'pd_desired_gravity': (-40.0, -18.0),
            'computed_torque': (-40.0, -5.0), 'augmented_pd': (-40.0, -5.0)}
KV_RANGE = {'pd_gravity': (-6.0, -1.0), 'pd_desired_gravity': (-6.0, -1.0),
            'computed_torque': (-6.0, -2.0), 'augmented_pd': (-6.0, -1.0)}

# Bounded and reproducible: a fixed seed (a different stream per law), no example database.
PROFILE = settings(max_examples=20, deadline=None, database=None, print_blob=True,
                   suppress_health_check=[HealthCheck.too_slow])
SEED = 20240


def symmetric(lo, hi):
    """Draw a symmetric 2x2 matrix with both eigenvalues in [lo, hi], any orientation."""
    lam = st.floats(lo, hi, allow_nan=False, allow_infinity=False)
    return st.tuples(lam, lam, st.floats(0.0, math.pi)).map(_compose)


def _compose(args):
    l1, l2, th = args
    r = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    k = r @ np.diag([l1, l2]) @ r.T
    return 0.5 * (k + k.T)  # exactly symmetric, as the validator's tolerance expects


angle = st.floats(-math.pi, math.pi, allow_nan=False)
# The start error: a direction and a size of 0.3 rad .. pi, so no draw starts at q_d.
start_error = st.tuples(st.floats(0.3, math.pi), angle).map(
    lambda ra: ra[0] * np.array([math.cos(ra[1]), math.sin(ra[1])]))


def converges(law_name, kp, kv, q_d, q0):
    law = ControlLaw(law_name, kp, kv, q_d, PLANT)
    traj = simulate(PLANT, law, q0, np.zeros(2), DURATION)
    err = np.degrees(np.abs(traj.q[-1] - q_d)).max()
    speed = np.degrees(np.abs(traj.dq[-1])).max()
    return err, speed


@pytest.mark.parametrize('law', list(KP_RANGE))
def test_accepted_gains_converge(law):
    @seed(SEED + list(KP_RANGE).index(law))
    @PROFILE
    @given(kp=symmetric(*KP_RANGE[law]), kv=symmetric(*KV_RANGE[law]),
           q_d=st.tuples(angle, angle), start=start_error)
    def prop(kp, kv, q_d, start):
        result = validate(law, kp, kv)
        # By construction every draw meets (21), (54), (64); augmented_pd's (100b) bound grows
        # with the spread of Kp, so some draws miss it (about 8 % in the sweep).
        assume(result.accepted)
        q_d = np.array(q_d)
        q0 = q_d + start
        err, speed = converges(law, kp, kv, q_d, q0)
        assert err < TOL_DEG and speed < TOL_DEG, (
            f'{law}: accepted gains Kp = {kp.ravel().tolist()}, Kv = {kv.ravel().tolist()}, '
            f'q_d = {np.degrees(q_d).tolist()} deg, q0 = {np.degrees(q0).tolist()} deg end '
            f'{err:.4g} deg from q_d (|dq| {speed:.4g} deg/s) after {DURATION:g} s')

    prop()


def test_zero_order_hold_limit():
    """Keep a finding as a test: the paper's conditions are for the continuous-time loop.

    With the command held over dt, the velocity loop M w' = Kv w becomes w+ = (I + dt M^-1 Kv) w,
    stable only while dt lambda_max(-M^-1 Kv) < 2. For Kv = -100 I at q1 - q2 = 0 (where M^-1 is
    largest) that needs dt < 0.84 ms: the validator accepts these gains (it checks (21) only),
    the 1 ms loop blows up, a 0.25 ms loop converges.
    """
    kp, kv = -20 * np.eye(2), -100 * np.eye(2)
    assert validate('pd_gravity', kp, kv).accepted
    lam = np.linalg.eigvals(np.linalg.solve(PLANT.inertia(np.zeros(2)), -kv)).real.max()
    dt_crit = 2.0 / lam
    assert 0.8e-3 < dt_crit < 0.9e-3
    q_d = np.array([math.pi / 2, -math.pi / 4])
    law = ControlLaw('pd_gravity', kp, kv, q_d, PLANT)
    try:
        traj = simulate(PLANT, law, np.zeros(2), np.zeros(2), 3.0, 1e-3)
        peak = np.abs(traj.dq).max()
    except SimulationError:
        peak = math.inf
    assert peak > 100.0  # rad/s: the sampled loop is unstable
    fine = simulate(PLANT, law, np.zeros(2), np.zeros(2), 3.0, 0.25e-3)
    assert np.abs(fine.dq).max() < 2.0
    assert np.abs(fine.dq[-1]).max() < np.abs(fine.dq).max()
