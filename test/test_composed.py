"""The composed executable ``arm``: plant and controller (and the recorder) in one process.

It must be the two-process set-up in every way a user can see: the same closed loop sample by
sample (lockstep equals the offline simulation), the same parameters and services under the
same names, the same SIGINT/SIGTERM ending, the same bag.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from planar_arm_sim.core.presets import preset_path
from planar_arm_sim.core.plant import clock_every, PLANT_TABLE
from planar_arm_sim.ros.qos import RECORD_QOS
from test.samples import assert_equals_offline, distinct_states, EQUIVALENCE_STEPS, offline
from test.test_isolation import DT, set_request, stamp_ns, VENV_BIN

pytestmark = pytest.mark.xdist_group('composed')


def arm_args(case: str, ns: str, *extra: str) -> list[str]:
    return ['--params-file', str(preset_path(case)), '-r', f'__ns:={ns}', '-p',
            f'dt:={DT}', *extra]


def call(ros, node, srv_type, name: str, request):
    """Call a service; the loop shares its executor: minutes as a guard on a busy box."""
    return ros.call(node.create_client(srv_type, name), request, timeout=300)


def bag_states(bag, topic: str) -> list[JointState]:
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [reader.deserialize(raw, c.msgtype)
                for c, _, raw in reader.messages(connections=conns)]


@pytest.mark.parametrize('case, ns', [('fig4', '/arm1'), ('fig8', '/arm3')])
def test_composed_lockstep_equals_offline_and_ends_cleanly(ros, procs, tmp_path, case, ns):
    """The states as the composed recorder took them, from t = 0, against the offline run.

    A probe in another process only tells how far the run is: on a loaded machine it can match
    the plant seconds after it started stepping (its controller is in the process already).
    """
    steps = EQUIVALENCE_STEPS
    bag = tmp_path / f'{case}_bag'
    probe = ros.node('composed_probe')
    seen: list[JointState] = []
    probe.create_subscription(JointState, f'{ns}/joint_states', seen.append, RECORD_QOS)
    arm = procs.start('arm', '--record', str(bag), ros_args=arm_args(case, ns))
    assert ros.spin_until(lambda: procs.running() and bool(seen) and stamp_ns(
        seen[-1]) > steps * int(DT * 1e9), timeout=900), f'{len(seen)} states'
    result = arm.stop()
    result.assert_clean()
    text = result.text
    states = bag_states(bag, f'{ns}/joint_states')
    assert_equals_offline(states, offline(case, steps, DT), steps, DT, f'{case} composed')
    # both nodes, by their own names, in the namespace; each logs its start-up line
    assert f'[{ns[1:]}.planar_arm_plant]: plant: mode lockstep, dt {DT:g} s' in text
    assert f'[{ns[1:]}.planar_arm_controller]: controller: law' in text
    assert 'plant: stopped at t = ' in text  # the one-line summary after SIGINT


def test_composed_nodes_keep_their_parameters_and_services(ros, procs, tmp_path):
    ns = '/arm2'
    probe = ros.node('composed_params')
    states: list[JointState] = []
    probe.create_subscription(JointState, f'{ns}/joint_states', states.append, RECORD_QOS)
    bag = tmp_path / 'params_bag'  # the states as the composed recorder took them
    arm = procs.start('arm', '--record', str(bag), ros_args=arm_args('fig4', ns))
    ctrl, plant = f'{ns}/planar_arm_controller', f'{ns}/planar_arm_plant'
    assert ros.spin_until(lambda: procs.running() and len(states) > 50, timeout=300)
    # gains that break eq. (54a): refused with the validator's reason, nothing changes
    res = call(ros, probe, SetParameters, f'{ctrl}/set_parameters',
               set_request([('kp', [-10.0, -1.0, -1.0, -20.0])])).results[0]
    assert not res.successful and 'eq. 54a' in res.reason and '9.9010' in res.reason
    res = call(ros, probe, SetParametersAtomically, f'{ctrl}/validate_gains',
               set_request([('kp', [-30.0, 0.0, 0.0, -30.0])], atomic=True)).result
    assert res.successful, res.reason
    res = call(ros, probe, SetParameters, f'{ctrl}/set_parameters',
               set_request([('kp', [-30.0, 0.0, 0.0, -30.0])])).results[0]
    assert res.successful, res.reason
    # the plant's read-only dt and its own service, under its own name
    res = call(ros, probe, SetParameters, f'{plant}/set_parameters',
               set_request([('dt', 0.002)])).results[0]
    assert not res.successful and 'read-only' in res.reason
    # a controller parameter is not the plant's: each node declares only its own
    res = call(ros, probe, SetParameters, f'{plant}/set_parameters',
               set_request([('kp', [-30.0, 0.0, 0.0, -30.0])])).results[0]
    assert not res.successful and "'kp' is not declared" in res.reason
    rsp = call(ros, probe, Trigger, f'{plant}/reset', Trigger.Request())
    assert rsp.success, rsp.message
    t_reset = int(round(float(rsp.message.rsplit('t = ', 1)[1].split()[0]) * 1e9))
    # the probe may be behind the plant: wait for the states after the reset
    assert ros.spin_until(lambda: stamp_ns(states[-1]) > t_reset + 20 * int(DT * 1e9),
                          timeout=300)
    arm.stop().assert_clean()
    states = distinct_states(bag_states(bag, f'{ns}/joint_states'))  # a re-sent state is one
    stamps = [stamp_ns(m) for m in states]
    assert stamps == [k * int(DT * 1e9) for k in range(len(stamps))]  # sim time only grows
    after = [m for m in states if stamp_ns(m) > t_reset]  # a step of sim time holds the reset
    assert after[0].position.tolist() == [0.0, 0.0], 'reset to the initial positions'
    assert after[5].position.tolist() != [0.0, 0.0], 'and the loop goes on from there'


def test_composed_record_holds_every_state_and_analyze_equals_simulate(ros, ros_env, tmp_path,
                                                                       procs):
    ns = '/arm4'
    bag = tmp_path / 'composed_bag'
    probe = ros.node('composed_rec')
    states: list[JointState] = []
    probe.create_subscription(JointState, f'{ns}/joint_states', states.append, RECORD_QOS)
    arm = procs.start('arm', '--record', str(bag), ros_args=arm_args('fig4', ns))
    assert ros.spin_until(lambda: procs.running() and bool(states) and stamp_ns(
        states[-1]) >= int(2.0e9), timeout=600)
    result = arm.stop()
    result.assert_clean()
    print(result.text[-1200:])
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        conns = [c for c in reader.connections if c.topic == f'{ns}/joint_states']
        recorded = [reader.deserialize(raw, c.msgtype)
                    for c, _, raw in reader.messages(connections=conns)]
    stamps = [stamp_ns(m) for m in distinct_states(recorded)]  # a re-sent state is one sample
    n = len(stamps)
    assert stamps == [k * int(DT * 1e9) for k in range(n)], 'states 0...N, no gap'
    # the recorder lost nothing the probe got (but the last); a re-sent state is one sample
    assert n >= len(distinct_states(states)) - 1
    assert counts[f'{ns}/effort_controller/commands'] >= n - 1
    # /clock every clock_every steps (a copy of a state sends none)
    every = clock_every(PLANT_TABLE['clock_publish_rate'].default, DT)
    assert counts['/clock'] == sum(k % every == 0 for k in range(n)) and every > 1
    got = json.loads(subprocess.run(
        [str(VENV_BIN / 'planar_arm'), 'analyze', str(bag), '--json', '--namespace', ns],
        env=ros_env, capture_output=True, text=True, timeout=120, check=True).stdout)
    sim = json.loads(subprocess.run(
        [str(VENV_BIN / 'planar_arm'), 'simulate', '--preset', 'fig4', '--dt', str(DT),
         '--duration', f'{got["t_final"]:.9f}', '--json'], env=ros_env, capture_output=True,
        text=True, timeout=120, check=True).stdout)
    assert got['samples'] == sim['samples'] == n and got['missing_samples'] == 0
    assert got['resent_samples'] == len(recorded) - n
    for key in ('q_final_link_deg', 'dq_final_link_deg_s', 'u_max', 'u_min'):
        np.testing.assert_allclose(np.asarray(got[key], dtype=float),
                                   np.asarray(sim[key], dtype=float), rtol=0, atol=1e-6,
                                   err_msg=key)


@pytest.mark.process
def test_composed_refusals_are_one_line(ros_env, tmp_path):
    exists = tmp_path / 'bag'
    exists.mkdir()
    proc = subprocess.run([str(VENV_BIN / 'arm'), '--record', str(exists)], env=ros_env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f'arm: error: --record: output directory {exists} already '
                                   'exists; bags are never overwritten')
    proc = subprocess.run([str(VENV_BIN / 'arm'), '--ros-args', '-p',
                           'kp:=[-10.0, -1.0, -1.0, -20.0]'], env=ros_env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert 'eq. 54a' in proc.stderr and 'Traceback' not in proc.stderr
    assert len([ln for ln in proc.stderr.splitlines() if 'FATAL' in ln]) == 1
