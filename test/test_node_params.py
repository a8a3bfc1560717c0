"""The nodes' parameter tables, the one check of a value, the divergence rule, the stamp helpers.

ROS-free but for the descriptor test (rcl_interfaces messages, no node): the tables are data.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from planar_arm_sim.arm.integrate import DIVERGENCE_RATE, simulate
from planar_arm_sim.arm.model import ArmModel, joint_to_link
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.errors import SimulationError
from planar_arm_sim.core.controller import CONTROLLER_PARAMETERS, CONTROLLER_TABLE, decide
from planar_arm_sim.core.names import (
    NS_PER_S, seconds_to_stamp, stamp_from_label, stamp_label, stamp_ns, stamp_seconds)
from planar_arm_sim.core.params import MODEL_PREFIX, value_refusal
from planar_arm_sim.core.plant import PLANT_PARAMETERS, PLANT_TABLE, plant_refusal, PlantCore


# --- the one check ---------------------------------------------------------------------------

@pytest.mark.parametrize('spec, value, says', [
    (CONTROLLER_TABLE['velocity_bound'], 0.0, 'velocity_bound must lie in [1e-06, 1000]'),
    (CONTROLLER_TABLE['velocity_bound'], math.nan, 'got nan'),
    (CONTROLLER_TABLE['velocity_bound'], 2, 'must be of type double'),
    (CONTROLLER_TABLE['kp'], [1, 2, 3, 4], 'write the numbers with a decimal point'),
    (CONTROLLER_TABLE['kp'], [-1.0, 0.0, 0.0], 'kp must have 4 elements; got 3: [-1.0, 0.0, 0.0]'),
    (CONTROLLER_TABLE['kv'], [-1.0, 0.0, 0.0, math.inf], 'kv[3] must be finite; got inf'),
    (CONTROLLER_TABLE['kp'], [-2e6, 0.0, 0.0, -1.0],
     'kp entries must lie within +-1e+06; got [-2000000.0, 0.0, 0.0, -1.0]'),
    (CONTROLLER_TABLE['q_desired'], [101.0, 0.0],
     'q_desired must lie within +-100 rad per joint; got [101.0, 0.0]'),
    (PLANT_TABLE['effort_limit'], [0.0, 1.0],
     'effort_limit must lie in [0.001, 1e+06] N m per joint; got [0.0, 1.0]'),
    (CONTROLLER_TABLE['control_law'], 'pid', 'control_law must be one of pd_gravity, '
     "pd_desired_gravity, computed_torque, augmented_pd; got 'pid'"),
    (PLANT_TABLE['mode'], 'fast', "mode must be one of lockstep, realtime; got 'fast'"),
    (PLANT_TABLE[MODEL_PREFIX + 'm1'], 0.0, 'model.m1 must lie in [1e-09, 1e+06]'),
])
def test_a_refused_value_is_named_with_its_bound(spec, value, says):
    reason = value_refusal(spec, value)
    assert says in reason, reason
    assert spec.name in reason


def test_every_default_passes_its_own_entry():
    for spec in PLANT_PARAMETERS + CONTROLLER_PARAMETERS:
        assert value_refusal(spec, spec.default) == '', spec
    assert plant_refusal({s.name: s.default for s in PLANT_PARAMETERS}) == ''
    assert decide({s.name: s.default for s in CONTROLLER_PARAMETERS}).successful


def test_cross_parameter_rules_stay_in_the_cores():
    values = {s.name: s.default for s in PLANT_PARAMETERS}
    # each initial velocity in bounds on its own, their link sum q2' = theta1' + theta2' not
    limit = DIVERGENCE_RATE
    reason = plant_refusal({**values, 'initial_velocities': [0.75 * limit, 0.75 * limit]})
    assert reason == (f'initial_velocities must keep |dq| <= {limit:g} rad/s (link coordinates); '
                      f'got {[0.75 * limit, 0.75 * limit]}')
    ctrl = {s.name: s.default for s in CONTROLLER_PARAMETERS}
    assert 'eq. 54a' in decide({**ctrl, 'kp': [-10.0, -1.0, -1.0, -20.0]}).reason


def test_descriptors_are_built_from_the_table():
    from rcl_interfaces.msg import ParameterType
    from planar_arm_sim.ros.ros_params import descriptor
    d = descriptor(CONTROLLER_TABLE['velocity_bound'])
    assert d.type == ParameterType.PARAMETER_DOUBLE and not d.read_only
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == \
        (1e-6, 1e3)
    d = descriptor(PLANT_TABLE['dt'])
    assert d.read_only and d.floating_point_range[0].to_value == 0.1
    d = descriptor(CONTROLLER_TABLE['kp'])
    assert d.type == ParameterType.PARAMETER_DOUBLE_ARRAY and not d.floating_point_range
    assert d.additional_constraints.startswith('4 doubles [k11, k12, k21, k22], each within '
                                               '[-1e+06, 1e+06]; symmetric')
    assert descriptor(PLANT_TABLE['mode']).additional_constraints == 'lockstep | realtime'


# --- one divergence rule for the offline run and the plant --------------------------------------

def test_lockstep_plant_diverges_at_the_step_simulate_does():
    """An unstable loop: the plant core stops at the very step simulate raises at, same state."""
    model = ArmModel()
    q_d = joint_to_link(np.array([math.pi / 2, -3 * math.pi / 4]))
    law = ControlLaw('pd_gravity', np.diag([20.0, 20.0]), np.diag([50.0, 50.0]), q_d, model)
    q0 = np.array([0.1, 0.2])
    with pytest.raises(SimulationError) as err:
        simulate(model, law, joint_to_link(q0), np.zeros(2), duration=10.0, dt=1e-3)
    step = int(re.search(r'\(step (\d+)\)', str(err.value)).group(1))
    assert step > 10, str(err.value)  # it took a while: the rule, not the first step, stopped it
    core = PlantCore(model, 1e-3, q0, [0.0, 0.0], effort_limit=(1e300, 1e300))
    steps = 0
    while not core.diverged:
        core.step(law.evaluate(*core.x))
        steps += 1
        assert steps <= 10_000
    assert steps == step + 1  # simulate's step k is the one whose result broke the rule
    assert f'|dq| > {DIVERGENCE_RATE:g} rad/s' in core.diverged
    last = re.search(r'q = \[([^\]]+)\] rad, dq = \[([^\]]+)\]', str(err.value))
    offline = [float(x) for x in (last.group(1) + ', ' + last.group(2)).split(', ')]
    assert list(core.x) == offline  # the last finite state, bit for bit
    assert max(abs(core.x[2]), abs(core.x[3])) > 1e4  # the old plant-only bound would have cut


# --- stamps ------------------------------------------------------------------------------------

class _Time:
    def __init__(self, sec: int, nanosec: int) -> None:
        self.sec, self.nanosec = sec, nanosec


class _Stamped:
    def __init__(self, sec: int, nanosec: int) -> None:
        self.header = type('Header', (), {'stamp': _Time(sec, nanosec)})()


def test_stamp_helpers():
    assert stamp_ns(_Time(3, 5)) == 3 * NS_PER_S + 5 == stamp_ns(_Stamped(3, 5))
    assert stamp_seconds(_Stamped(2, 500_000_000)) == 2.5
    assert seconds_to_stamp(2.0005) == (2, 500_000)
    assert seconds_to_stamp(stamp_seconds(_Time(12, 3_000_000))) == (12, 3_000_000)
    assert stamp_from_label(stamp_label(*seconds_to_stamp(1.25))) == 1_250_000_000
