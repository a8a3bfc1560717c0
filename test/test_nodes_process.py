"""The installed executables as separate processes, started as `ros2 run` would start them.

From lib/planar_arm_sim/ of a `colcon build`, talking over DDS on loopback.
"""

from __future__ import annotations

import signal

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from planar_arm_sim.arm.model import joint_to_link
from planar_arm_sim.core.presets import load_case
from planar_arm_sim.ros.qos import RECORD_QOS


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_two_processes_reach_q_d_and_exit_cleanly(ros, colcon_install, procs, sig):
    params = str(colcon_install.prefix / 'share' / 'planar_arm_sim' / 'config' / 'paper' /
                 'fig4.yaml')
    probe = ros.node('probe')
    states: list[JointState] = []
    probe.create_subscription(JointState, '/joint_states', states.append, RECORD_QOS)
    for name in ('plant', 'controller'):
        procs.start(name, install=colcon_install, ros_args=['--params-file', params])

    def done() -> bool:  # 5.5 s of sim time
        return procs.running() and bool(states) and (
            states[-1].header.stamp.sec, states[-1].header.stamp.nanosec) >= (5, 500_000_000)
    assert ros.spin_until(done, timeout=600), f'only {len(states)} states in 600 s'
    results = procs.stop_all(sig=sig)
    for result in results:
        result.assert_clean()
    case = load_case('fig4')
    q = joint_to_link(states[-1].position)
    assert np.degrees(np.abs(q - case.q_desired_link)).max() < 0.01
    assert 'law pd_desired_gravity' in results[1].err  # the one-line start-up summary
    assert 'mode lockstep' in results[0].err


def test_controller_refuses_to_start_on_gains_that_break_the_conditions(colcon_install, procs):
    proc = procs.start('controller', install=colcon_install, ros_args=[
        '-p', 'control_law:=pd_desired_gravity', '-p', 'kp:=[-10.0, -1.0, -1.0, -20.0]'])
    code, out, err = proc.wait()  # it must exit by itself
    assert code == 1
    assert 'eq. 54a' in err and '9.9010' in err
    assert 'Traceback' not in err


def test_plant_refuses_a_bad_mode_at_start(colcon_install, procs):
    code, out, err = procs.start('plant', install=colcon_install,
                                 ros_args=['-p', 'mode:=fast']).wait()
    assert code == 1
    assert "mode must be one of lockstep, realtime; got 'fast'" in err
    assert 'Traceback' not in err


def test_integer_gains_in_a_params_file_are_refused_with_a_reason(colcon_install, procs,
                                                                  tmp_path):
    params = tmp_path / 'ints.yaml'
    params.write_text('planar_arm_controller:\n  ros__parameters:\n'
                      '    kp: [-15, -1, -1, -20]\n', encoding='utf-8')
    code, out, err = procs.start('controller', install=colcon_install,
                                 ros_args=['--params-file', str(params)]).wait()
    assert code == 1
    assert 'kp' in err and 'Traceback' not in err
