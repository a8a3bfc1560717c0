"""The installed executables as separate processes, started as `ros2 run` would start them.

From lib/planar_arm_sim/ of a `colcon build`, talking over DDS on loopback.
"""

from __future__ import annotations

import signal
import subprocess

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from planar_arm_sim.arm.model import joint_to_link
from planar_arm_sim.arm.presets import load_case
from planar_arm_sim.nodes.ros_common import RECORD_QOS


def start(install, name: str, *ros_args: str) -> subprocess.Popen:
    cmd = [str(install.executable(name)), '--ros-args', *ros_args]
    # own process group, as a terminal would give it; we signal only this PID
    return subprocess.Popen(cmd, env=install.env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def finish(proc: subprocess.Popen, sig: int | None = signal.SIGINT, timeout: float = 20.0):
    """Send ``sig`` (None: none, wait for it to exit by itself) and collect the outcome."""
    if sig is not None and proc.poll() is None:
        proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f'{proc.args[0]} did not exit within {timeout} s of signal {sig}')
    return proc.returncode, out, err


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_two_processes_reach_q_d_and_exit_cleanly(ros, colcon_install, sig):
    params = str(colcon_install.prefix / 'share' / 'planar_arm_sim' / 'config' / 'paper' /
                 'fig4.yaml')
    probe = ros.node('probe')
    states: list[JointState] = []
    probe.create_subscription(JointState, '/joint_states', states.append, RECORD_QOS)
    procs = [start(colcon_install, 'plant', '--params-file', params),
             start(colcon_install, 'controller', '--params-file', params)]
    try:
        def done() -> bool:
            assert all(p.poll() is None for p in procs), 'a node exited early'
            return bool(states) and states[-1].header.stamp.sec >= 5 and \
                states[-1].header.stamp.nanosec >= 500_000_000
        assert ros.spin_until(done, timeout=600), f'only {len(states)} states in 600 s'
    finally:
        results = [finish(p, sig) for p in procs]
    for code, out, err in results:
        assert code == 0, f'exit code {code}\n{err[-2000:]}'
        assert 'Traceback' not in err + out, err[-2000:]
    case = load_case('fig4')
    q = joint_to_link(states[-1].position)
    assert np.degrees(np.abs(q - case.q_desired_link)).max() < 0.01
    assert 'law pd_desired_gravity' in results[1][2]  # the one-line start-up summary
    assert 'mode lockstep' in results[0][2]


def test_controller_refuses_to_start_on_gains_that_break_the_conditions(colcon_install):
    proc = start(colcon_install, 'controller', '-p', 'control_law:=pd_desired_gravity',
                 '-p', 'kp:=[-10.0, -1.0, -1.0, -20.0]')
    code, out, err = finish(proc, None, timeout=30)  # it must exit by itself
    assert code == 1
    assert 'eq. 54a' in err and '9.9010' in err
    assert 'Traceback' not in err


def test_plant_refuses_a_bad_mode_at_start(colcon_install):
    code, out, err = finish(start(colcon_install, 'plant', '-p', 'mode:=fast'), None,
                            timeout=30)
    assert code == 1
    assert "mode must be one of lockstep, realtime; got 'fast'" in err
    assert 'Traceback' not in err


def test_integer_gains_in_a_params_file_are_refused_with_a_reason(colcon_install, tmp_path):
    params = tmp_path / 'ints.yaml'
    params.write_text('planar_arm_controller:\n  ros__parameters:\n'
                      '    kp: [-15, -1, -1, -20]\n', encoding='utf-8')
    code, out, err = finish(start(colcon_install, 'controller', '--params-file', str(params)),
                            None, timeout=30)
    assert code == 1
    assert 'kp' in err and 'Traceback' not in err
