"""Damaged bags: ``planar_arm analyze`` checks a bag against its own counts and checksums.

A shortfall is one line and exit 2, or with ``--allow-partial`` an analysis of what is intact
that says how much that is; ``planar_arm reindex`` recovers a bag without metadata.yaml (a
recording killed with SIGKILL: its .mcap cut off, without summary or footer). The bags are
written offline with rosbags, as the recorder writes them (MCAP chunks of 1 MiB, no chunk
CRCs), except the one that tests the CRC check (written with the mcap library, which computes
them, as rosbag2's MCAP plugin does).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import re
import shutil

import numpy as np
import pytest
from rosbags.interfaces import (
    Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime)
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import StoragePlugin
import yaml

from planar_arm_sim.arm.integrate import simulate
from planar_arm_sim.arm.model import ArmModel, joint_to_link
from planar_arm_sim.core.presets import load_case
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.tools import analyze
from planar_arm_sim.tools.cli import main
from test.test_analyze import _fig4_declarations, write_run_bag

NEVER = QosTime(9223372036, 854775807)
# what the recorder lists for the plant's topics: reliable, volatile
OFFERED = (Qos(QosHistory.UNKNOWN, 0, QosReliability.RELIABLE, QosDurability.VOLATILE, NEVER,
               NEVER, QosLiveliness.AUTOMATIC, NEVER, False),)
STATES = 734  # the damaged bag's /joint_states messages
LONG_STATES = 9001  # three chunks (rosbags closes a chunk past 1 MiB)
MESSAGE_RECORD_BYTES = 9 + 22  # opcode, length; channel, sequence, log and publish time
CHUNK_DATA_AT = 9 + 8 + 8 + 8 + 4 + 4 + 0 + 8  # an uncompressed chunk's records start here


def fig4_run(duration: float):
    case = load_case('fig4')
    plant = ArmModel()
    q_d = joint_to_link(np.array(case.q_desired_joint))
    law = ControlLaw(case.law, np.reshape(case.kp, (2, 2)), np.reshape(case.kv, (2, 2)), q_d,
                     plant)
    return simulate(plant, law, np.zeros(2), np.zeros(2), duration, case.dt)


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """Write the whole bags: ``good`` (734 states, 1 chunk), ``long`` (9001 states, 3)."""
    root = tmp_path_factory.mktemp('whole')
    out = {}
    for name, states in (('good', STATES), ('long', LONG_STATES)):
        traj = fig4_run((states - 1) * 1e-3)
        assert len(traj.t) == states
        write_run_bag(root / name, 'mcap', traj, _fig4_declarations(), qos=OFFERED)
        out[name] = root / name
    return out


def copy(bag: Path, tmp_path: Path, name: str = 'bag') -> Path:
    dst = tmp_path / name
    shutil.copytree(bag, dst)
    return dst


def data_file(bag: Path) -> Path:
    return next(bag.glob('*.mcap'))


def overwrite(path: Path, at: int, data: bytes) -> None:
    with path.open('r+b') as f:
        f.seek(at)
        f.write(data)


def error_line(capsys, *argv: str) -> str:
    """Run planar_arm; assert exit 2 with one line on stderr and nothing else; return it."""
    assert main(list(argv)) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and 'Traceback' not in captured.err, captured.err
    assert captured.out == ''
    return err[0]


def analysis(capsys, bag: Path, *flags: str) -> dict:
    assert main(['analyze', str(bag), '--json', *flags]) == 0
    return json.loads(capsys.readouterr().out)


def readable(line: str, topic: str = '/joint_states', of: int = STATES) -> int:
    """Return N of '<topic> N of <of> messages readable' in an error or partial line."""
    found = re.search(rf'{re.escape(topic)}:? (\d+) of {of} messages', line)
    assert found, line
    return int(found.group(1))


def assert_states_are_the_originals(bag: Path, whole: Path, at_most: int) -> analyze.BagRun:
    """Every state read from the damaged bag is the whole bag's state at its stamp, exactly."""
    run = analyze.read_bag(bag, allow_partial=True)
    ref = analyze.read_bag(whole)
    k = np.rint(run.t / 1e-3).astype(int)
    assert len(run.t) < at_most and len(set(k)) == len(k)
    np.testing.assert_array_equal(run.t, ref.t[k])
    for got, want in ((run.position, ref.position), (run.velocity, ref.velocity),
                      (run.effort, ref.effort)):
        np.testing.assert_array_equal(got, want[k])
    return run


def assert_partial(capsys, bag: Path, whole: Path, expected: int = STATES) -> dict:
    """--allow-partial: the first line and the JSON say how much of the states was read."""
    assert main(['analyze', str(bag), '--allow-partial']) == 0
    first = capsys.readouterr().out.splitlines()[0]
    found = re.match(rf'partial bag: (\d+) of {expected} /joint_states', first)
    assert found, first
    n = int(found.group(1))
    assert first == (f'partial bag: {n} of {expected} /joint_states messages '
                     f'({100 * n / expected:.1f} %) readable'), first
    out = analysis(capsys, bag, '--allow-partial')
    part = out['partial']
    assert part['topic'] == '/joint_states'
    assert (part['readable'], part['expected']) == (n, expected)
    assert part['fraction'] == pytest.approx(n / expected, abs=1e-12)
    assert part['topics']['/joint_states'] == {'readable': n, 'expected': expected}
    assert out['samples'] == n  # this bag holds no re-sent copy
    assert_states_are_the_originals(bag, whole, expected)
    return out


# --- whole bags ---------------------------------------------------------------------------------

def test_a_whole_bag_is_whole(bags, capsys):
    out = analysis(capsys, bags['good'])
    assert out['samples'] == STATES and out['partial'] is None
    assert out['topics']['/joint_states']['messages'] == STATES
    assert main(['analyze', str(bags['good']), '--allow-partial']) == 0
    assert not capsys.readouterr().out.startswith('partial')


# --- damage in the middle of the file ---------------------------------------------------------

@pytest.mark.parametrize('seed', range(5))
def test_4_kib_of_random_bytes_is_one_line_naming_what_is_missing(bags, tmp_path, capsys, seed):
    bag = copy(bags['good'], tmp_path)
    f = data_file(bag)
    overwrite(f, f.stat().st_size // 3, np.random.default_rng(seed).bytes(4096))
    line = error_line(capsys, 'analyze', str(bag))
    assert line.startswith(f'planar_arm analyze: error: damaged bag {bag}: ')
    assert readable(line) < STATES
    assert re.search(r'chunk 1 at byte \d+', line) and '--allow-partial' in line
    assert_partial(capsys, bag, bags['good'])


@pytest.mark.parametrize('shift', [0, 2, 4, 7, 8])
def test_64_kib_of_zeros_is_one_line_naming_what_is_missing(bags, tmp_path, capsys, shift):
    bag = copy(bags['good'], tmp_path)
    f = data_file(bag)
    overwrite(f, f.stat().st_size // 3 + 97 * shift, bytes(65536))
    line = error_line(capsys, 'analyze', str(bag))
    assert readable(line) < STATES and re.search(r'chunk 1 at byte \d+', line)
    out = assert_partial(capsys, bag, bags['good'])
    # the states on both sides of the damage are read: a gap, warned about
    assert out['t_start'] == 0.0 and out['t_final'] == pytest.approx((STATES - 1) * 1e-3)
    assert out['missing_samples'] == STATES - out['samples'] and len(out['gaps']) == 1


@pytest.mark.parametrize('seed', range(3))
def test_damaged_message_indexes_are_one_line(bags, tmp_path, capsys, seed):
    """Overwrite 64 KiB from the middle of the chunk's indexes on, into the summary.

    Index offsets that point anywhere, past the chunk's end too, and no summary to go by.
    """
    from mcap.reader import make_reader
    bag = copy(bags['good'], tmp_path)
    f = data_file(bag)
    with f.open('rb') as stream:
        chunk = make_reader(stream).get_summary().chunk_indexes[0]
    indexes_at = chunk.chunk_start_offset + chunk.chunk_length
    overwrite(f, indexes_at + chunk.message_index_length // 2,
              np.random.default_rng(seed).bytes(65536))
    line = error_line(capsys, 'analyze', str(bag))
    assert line.startswith(f'planar_arm analyze: error: damaged bag {bag}: good.mcap: ')
    assert f'planar_arm reindex {bag}' in line  # the summary is lost
    # the chunk's records are whole: every state is read
    out = analysis(capsys, bag, '--allow-partial')
    assert (out['partial']['readable'], out['samples']) == (STATES, STATES)
    assert_states_are_the_originals(bag, bags['good'], STATES + 1)


def test_metadata_counting_more_messages_than_the_file_holds(bags, tmp_path, capsys):
    bag = copy(bags['good'], tmp_path)
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    for t in info['topics_with_message_count']:
        if t['topic_metadata']['name'] == '/joint_states':
            t['message_count'] = 800
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(meta))
    line = error_line(capsys, 'analyze', str(bag))
    assert readable(line, of=800) == STATES
    assert_partial(capsys, bag, bags['good'], expected=800)


def test_metadata_counting_more_rows_than_a_sqlite3_bag_holds(tmp_path, capsys):
    bag = tmp_path / 'db'
    write_run_bag(bag, 'sqlite3', fig4_run((STATES - 1) * 1e-3))
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
    for t in meta['rosbag2_bagfile_information']['topics_with_message_count']:
        if t['topic_metadata']['name'] == '/clock':
            t['message_count'] += 10
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(meta))
    line = error_line(capsys, 'analyze', str(bag))
    assert readable(line, '/clock', STATES + 10) == STATES
    out = analysis(capsys, bag, '--allow-partial')
    assert out['partial']['topics']['/clock'] == {'readable': STATES, 'expected': STATES + 10}
    assert out['partial']['readable'] == out['partial']['expected'] == STATES


def test_a_failing_chunk_checksum_is_named(bags, tmp_path, capsys):
    """A chunk with a CRC (rosbag2's writer computes them) that fails is dropped whole."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer as McapWriter
    bag = tmp_path / 'crc'
    bag.mkdir()
    src = data_file(bags['good'])
    with src.open('rb') as f, (bag / 'crc.mcap').open('wb') as out:
        reader = make_reader(f)
        summary = reader.get_summary()
        w = McapWriter(out, compression=CompressionType.NONE)
        w.start(profile='ros2')
        schemas = {i: w.register_schema(s.name, s.encoding, s.data)
                   for i, s in summary.schemas.items()}
        channels = {i: w.register_channel(c.topic, c.message_encoding, schemas[c.schema_id],
                                          c.metadata) for i, c in summary.channels.items()}
        payload = None
        for _, channel, msg in reader.iter_messages(log_time_order=False):
            w.add_message(channels[channel.id], msg.log_time, msg.data, msg.publish_time,
                          msg.sequence)
            if channel.topic == '/joint_states' and payload is None:
                payload = msg.data
        w.finish()
    meta = (bags['good'] / 'metadata.yaml').read_text().replace('good.mcap', 'crc.mcap')
    (bag / 'metadata.yaml').write_text(meta)
    assert analysis(capsys, bag)['samples'] == STATES
    # one bit of one position, the record's framing untouched
    data = (bag / 'crc.mcap').read_bytes()
    at = data.index(payload) + len(payload) - 20
    overwrite(bag / 'crc.mcap', at, bytes([data[at] ^ 1]))
    line = error_line(capsys, 'analyze', str(bag))
    assert re.search(r'chunk 1 at byte \d+: checksum mismatch', line), line
    assert readable(line) == 0


# --- a recording cut off: no summary, no footer, no metadata.yaml -------------------------------

def test_a_file_cut_off_names_the_reindex_command(bags, tmp_path, capsys):
    bag = copy(bags['long'], tmp_path)
    f = data_file(bag)
    os.truncate(f, 2 * f.stat().st_size // 3)
    line = error_line(capsys, 'analyze', str(bag))
    assert 'cut off at byte' in line and f'planar_arm reindex {bag}' in line
    assert_partial(capsys, bag, bags['long'], expected=LONG_STATES)


def test_a_lone_mcap_file_cut_off(bags, tmp_path, capsys):
    """Without metadata.yaml and summary nothing counts the messages: the line says so."""
    f = tmp_path / 'lone' / 'run.mcap'
    f.parent.mkdir()
    f.write_bytes(data_file(bags['good']).read_bytes()[:150_000])
    line = error_line(capsys, 'analyze', str(f))
    assert 'run.mcap: cut off at byte 150000' in line
    assert line.endswith(f'planar_arm reindex {f.parent} recovers it')
    assert main(['analyze', str(f), '--allow-partial']) == 0
    first = capsys.readouterr().out.splitlines()[0]
    n = assert_states_are_the_originals(f, bags['good'], STATES).t.size
    assert first == (f'partial bag: {n} /joint_states messages readable, of a number nothing '
                     'in the bag counts')
    assert analysis(capsys, f, '--allow-partial')['partial']['fraction'] is None


def killed_recording(whole: Path, out: Path) -> tuple[list[tuple[bytes, dict]], list]:
    """Return what a recorder killed right after writing a chunk leaves, for each chunk.

    The whole bag's messages are written again as the recorder writes them (rosbags Writer,
    same connections). For each chunk as it reaches the disk: the file's bytes then and the
    messages per topic written until then; and the (topic, record size) of every message in
    the order written.
    """
    writer = Writer(out / 'copy', version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    snapshots, records = [], []
    with Reader(whole) as reader:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data,
                                             rihs01=c.digest,
                                             offered_qos_profiles=c.ext.offered_qos_profiles)
                 for c in reader.connections}
        counts = {c.topic: 0 for c in reader.connections}
        for conn, ns, data in reader.messages():
            writer.write(conns[conn.id], ns, data)
            counts[conn.topic] += 1
            records.append((conn.topic, MESSAGE_RECORD_BYTES + len(data)))
            if len(writer.storage.chunks) > len(snapshots):
                writer.storage.bio.flush()
                snapshots.append(((out / 'copy' / 'copy.mcap').read_bytes(), dict(counts)))
    writer.close()
    return snapshots, records


def test_a_killed_recording_is_recovered_by_reindex(bags, tmp_path, capsys):
    snapshots, _ = killed_recording(bags['long'], tmp_path)
    data, counts = snapshots[1]
    bag = tmp_path / 'killed'
    bag.mkdir()
    (bag / 'killed_0.mcap').write_bytes(data)
    line = error_line(capsys, 'analyze', str(bag))
    assert line == (f'planar_arm analyze: error: not a rosbag2 bag: {bag} is a directory '
                    'without metadata.yaml; a recording that was not closed is recovered by: '
                    f'planar_arm reindex {bag}')
    assert main(['reindex', str(bag)]) == 0
    said = capsys.readouterr().out
    assert 'killed_0.mcap' in said and 'metadata.yaml' in said
    assert (bag / 'killed_0.mcap.orig').read_bytes() == data
    with Reader(bag) as reader:  # what `ros2 bag info` reads
        assert {c.topic: c.msgcount for c in reader.connections} == counts
        assert sum(1 for _ in reader.messages()) == sum(counts.values())
    out = analysis(capsys, bag)
    assert out['partial'] is None and out['samples'] == counts['/joint_states'] < LONG_STATES
    run = analyze.read_bag(bag)
    ref = analyze.read_bag(bags['long'])
    n = len(run.t)
    np.testing.assert_array_equal(run.t, ref.t[:n])
    np.testing.assert_array_equal(run.position, ref.position[:n])


def test_a_recording_cut_inside_a_chunk_keeps_every_whole_record(bags, tmp_path, capsys):
    snapshots, records = killed_recording(bags['long'], tmp_path)
    (first, counts), (full, _) = snapshots[:2]
    # the second chunk's first 1000 records whole and 5 bytes of the next one: every
    # connection was added before the first message, so the chunk holds messages only
    written = sum(counts.values())
    keep = records[written:written + 1000]
    cut = len(first) + CHUNK_DATA_AT + sum(size for _, size in keep) + 5
    bag = tmp_path / 'cut'
    bag.mkdir()
    (bag / 'cut.mcap').write_bytes(full[:cut])
    for topic, _ in keep:
        counts[topic] += 1
    assert main(['reindex', str(bag)]) == 0
    capsys.readouterr()
    with Reader(bag) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == counts
    out = analysis(capsys, bag)
    assert out['samples'] == counts['/joint_states'] and out['missing_samples'] == 0


def test_a_missing_metadata_yaml_is_reindexed_to_the_same_bag(bags, tmp_path, capsys):
    whole = analysis(capsys, bags['good'])
    bag = copy(bags['good'], tmp_path, 'good')
    before = data_file(bag).read_bytes()
    (bag / 'metadata.yaml').unlink()
    assert f'planar_arm reindex {bag}' in error_line(capsys, 'analyze', str(bag))
    assert main(['reindex', str(bag)]) == 0
    capsys.readouterr()
    assert data_file(bag).read_bytes() == before and not list(bag.glob('*.orig'))
    got = analysis(capsys, bag)
    assert got.pop('bag') == str(bag) and whole.pop('bag') == str(bags['good'])
    assert got == whole
    want = yaml.safe_load((bags['good'] / 'metadata.yaml').read_text())
    want = want['rosbag2_bagfile_information']
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    for key in ('version', 'storage_identifier', 'relative_file_paths', 'message_count',
                'topics_with_message_count'):
        assert info[key] == want[key], key
    with Reader(bag) as reader, Reader(bags['good']) as ref:
        assert [c._replace(owner=None) for c in reader.connections] == [
            c._replace(owner=None) for c in ref.connections]
        assert (reader.start_time, reader.end_time) == (ref.start_time, ref.end_time)


# --- what reindex refuses -----------------------------------------------------------------------

def test_reindex_refuses_what_it_cannot_recover(bags, tmp_path, capsys):
    line = error_line(capsys, 'reindex', str(tmp_path / 'nothing'))
    assert line == f'planar_arm reindex: error: no such bag directory: {tmp_path / "nothing"}'
    empty = tmp_path / 'empty'
    empty.mkdir()
    assert error_line(capsys, 'reindex', str(empty)) == (
        f'planar_arm reindex: error: {empty} holds no .mcap file (reindex reads MCAP bags)')
    header_only = tmp_path / 'header_only'
    header_only.mkdir()
    header = data_file(bags['good']).read_bytes()[:43]  # magic and header record
    (header_only / 'x.mcap').write_bytes(header)
    assert 'x.mcap holds no intact message' in error_line(capsys, 'reindex', str(header_only))
    kept = copy(bags['long'], tmp_path, 'kept')
    os.truncate(data_file(kept), 100_000)
    (kept / 'long.mcap.orig').write_bytes(b'')
    line = error_line(capsys, 'reindex', str(kept))
    assert line == (f'planar_arm reindex: error: {kept / "long.mcap.orig"} exists: reindex '
                    'keeps the original of a file it rewrites there; move it away first')
