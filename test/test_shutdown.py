"""SIGINT/SIGTERM at random moments of a busy loop.

The plant, the controller and the recorder (started as `make demo RECORD=…` starts them)
exit 0 with nothing on stderr but their log lines.

The moment is chosen by counting /joint_states samples, not by sleeping; the seed is fixed so a
failing cycle can be run again.
"""

from __future__ import annotations

from pathlib import Path
import random
import re
import signal
import subprocess

from sensor_msgs.msg import JointState

from planar_arm_sim.tools.demo import executable
from planar_arm_sim.nodes.ros_common import RECORD_QOS

REPO = Path(__file__).resolve().parent.parent
CYCLES = 20
SEED = 9
FORBIDDEN = ('Traceback', 'FATAL', 'Exception', 'Failed to publish', 'ERROR')
# what the nodes may print on stderr: rcutils log lines of their own (start-up and exit lines)
LOG_LINE = re.compile(r'^\[(INFO|WARN)\] \[\d+\.\d+\] \[planar_arm_(plant|controller)\]: ')


class Started:
    def __init__(self, name: str, args: list[str], env: dict[str, str], tmp: Path) -> None:
        self.name = name
        self.out = open(tmp / f'{name}.out', 'w+', encoding='utf-8')
        self.err = open(tmp / f'{name}.err', 'w+', encoding='utf-8')
        self.proc = subprocess.Popen(executable(name) + args, env=env, stdout=self.out,
                                     stderr=self.err, text=True, start_new_session=True)

    def printed(self, text: str) -> bool:
        self.out.flush()
        self.err.flush()
        return any(text in f.read_text(encoding='utf-8') for f in (
            Path(self.out.name), Path(self.err.name)))

    def finish(self) -> tuple[int | None, str, str]:
        try:
            code = self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            code = None
        self.out.seek(0)
        self.err.seek(0)
        out, err = self.out.read(), self.err.read()
        self.out.close()
        self.err.close()
        return code, out, err


def test_random_stops_of_a_busy_loop_are_quiet(ros, ros_env, tmp_path):
    rng = random.Random(SEED)
    probe = ros.node('shutdown_probe')
    states: list[JointState] = []
    probe.create_subscription(JointState, '/joint_states', states.append, RECORD_QOS)
    params = str(REPO / 'config' / 'paper' / 'fig4.yaml')
    noisy = []
    for cycle in range(CYCLES):
        mode = rng.choice(['lockstep', 'lockstep', 'realtime'])
        n_stop = rng.choice([1, rng.randint(2, 100), rng.randint(100, 800)])
        sig = rng.choice([signal.SIGINT, signal.SIGTERM])
        tmp = tmp_path / f'cycle{cycle}'
        tmp.mkdir()
        ros_args = ['--ros-args', '--params-file', params]
        procs = [Started('recorder', ['-o', str(tmp / 'bag')], ros_env, tmp),
                 Started('plant', ros_args + ['-p', f'mode:={mode}'], ros_env, tmp),
                 Started('controller', ros_args, ros_env, tmp)]
        try:
            def alive() -> bool:
                assert all(p.proc.poll() is None for p in procs), 'a process exited early'
                return True

            # all three in their loops (each says so once its signal handlers are set) ...
            ready = ('recorder: recording', 'plant: mode', 'controller: law')
            assert ros.spin_until(lambda: alive() and all(
                p.printed(text) for p, text in zip(procs, ready)), timeout=180), cycle
            # ... and n_stop states of this cycle's loop counted
            ros.spin_for(0.2)  # whatever the last cycle's plant left queued
            del states[:]
            assert ros.spin_until(lambda: alive() and len(states) >= n_stop, timeout=180), \
                f'cycle {cycle}: {len(states)} states'
        finally:
            order = list(procs)
            rng.shuffle(order)
            for p in order:
                if p.proc.poll() is None:
                    p.proc.send_signal(sig)
            results = {p.name: p.finish() for p in procs}
        for name, (code, out, err) in results.items():
            bad = [w for w in FORBIDDEN if w in err or w in out]
            foreign = [line for line in err.splitlines() if not LOG_LINE.match(line)]
            if code != 0 or bad or foreign:
                noisy.append(f'cycle {cycle} ({mode}, {signal.Signals(sig).name} after '
                             f'{n_stop} states) {name}: exit {code}, {bad}, stderr:\n'
                             f'{err[-1500:]}')
        assert 'recorder: closed' in results['recorder'][1]
        assert 'plant: stopped at t = ' in results['plant'][2]
    assert not noisy, '\n'.join(noisy)
