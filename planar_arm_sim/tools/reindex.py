"""``planar_arm reindex BAG_DIR``: an MCAP bag's metadata.yaml rebuilt from its files.

As ``ros2 bag reindex`` does, for the bags this package's recorder writes and any other MCAP
bag: every ``*.mcap`` file of the directory is checked (:mod:`planar_arm_sim.tools.mcap_check`);
one that is whole (summary, footer, every chunk intact) is kept as it is, one that is not — a
recording killed before it was closed (SIGKILL, power loss) is cut off, with no summary and no
footer — is written again with the records that are intact (``mcap`` library, its chunks with
checksums), the original kept beside it as ``NAME.mcap.orig``. metadata.yaml (rosbag2 version 9,
what Jazzy writes) then lists every topic with the messages the files now hold; a metadata.yaml
already there is kept as ``metadata.yaml.orig``. A kept original is never overwritten.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import os
from pathlib import Path
import re
from typing import Any

from planar_arm_sim.core.bag_writer import BAG_VERSION, ROS_DISTRO
from planar_arm_sim.errors import BagError
from planar_arm_sim.tools.analyze import mcap_tools

HELP = "rebuild an MCAP bag's metadata.yaml from its files (one cut off: from its whole records)"
KEPT = '.orig'  # the suffix of an original kept beside what replaces it


@dataclass
class FileSummary:
    """One file as reindexed: its name, channels, messages per channel and log-time span."""

    name: str
    checked: Any  # mcap_check.McapCheck
    counts: dict[int, int]
    start_ns: int
    end_ns: int
    rewritten: bool


def _natural(path: Path) -> list[Any]:
    """Sort key: 'bag_10.mcap' after 'bag_9.mcap' (rosbag2 numbers its split files)."""
    return [int(part) if part.isdigit() else part for part in re.split(r'(\d+)', path.name)]


def _messages_of(checked: Any) -> tuple[dict[int, int], int, int]:
    """Return the intact messages per channel and their first and last log times."""
    counts: dict[int, int] = {}
    start, end = 2**63 - 1, 0
    for channel, msg in checked.messages():
        counts[channel.id] = counts.get(channel.id, 0) + 1
        start, end = min(start, msg.log_time), max(end, msg.log_time)
    return counts, start, end


def rewrite(checked: Any, out: Path) -> None:
    """Write the intact records of ``checked`` to a new MCAP file ``out`` (profile ros2)."""
    from mcap.writer import CompressionType, Writer
    with out.open('xb') as f:
        writer = Writer(f, compression=CompressionType.NONE)
        writer.start(profile='ros2', library='planar_arm reindex')
        schemas = {sid: writer.register_schema(s.name, s.encoding, s.data)
                   for sid, s in sorted(checked.schemas.items())}
        channels = {cid: writer.register_channel(c.topic, c.message_encoding,
                                                 schemas.get(c.schema_id, 0), dict(c.metadata))
                    for cid, c in sorted(checked.channels.items())}
        for channel, msg in checked.messages():
            writer.add_message(channels[channel.id], msg.log_time, msg.data, msg.publish_time,
                               msg.sequence)
        writer.finish()


def _type_hash(checked: Any, channel: Any) -> str:
    """Return the RIHS01 hash of a channel's type, from its schema ('' if it has none)."""
    schema = checked.schemas.get(channel.schema_id)
    if channel.metadata.get('topic_type_hash'):
        return channel.metadata['topic_type_hash']
    if schema is None or schema.encoding != 'ros2msg':
        return ''
    from rosbags.typesys import get_typestore, get_types_from_msg, Stores
    try:
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(schema.data.decode(), schema.name))
        return str(store.hash_rihs01(schema.name))
    except Exception:  # a definition rosbags cannot parse: the hash is optional
        return ''


def metadata(files: list[FileSummary]) -> dict[str, Any]:
    """Return metadata.yaml's content for the files (rosbag2 version 9)."""
    import yaml
    topics: dict[tuple[str, str], dict[str, Any]] = {}
    for f in files:
        for cid, channel in sorted(f.checked.channels.items()):
            key = (channel.topic, f.checked.msgtype(channel))
            if key not in topics:
                qos = yaml.safe_load(channel.metadata.get('offered_qos_profiles', '')) or []
                topics[key] = {'topic_metadata': {
                    'name': channel.topic, 'type': key[1],
                    'serialization_format': channel.message_encoding,
                    'offered_qos_profiles': qos,
                    'type_description_hash': _type_hash(f.checked, channel)},
                    'message_count': 0}
            topics[key]['message_count'] += f.counts.get(cid, 0)
    counted = [f for f in files if sum(f.counts.values())]
    start = min((f.start_ns for f in counted), default=0)
    end = max((f.end_ns for f in counted), default=0)
    total = sum(sum(f.counts.values()) for f in files)
    return {'rosbag2_bagfile_information': {
        'version': BAG_VERSION,
        'storage_identifier': 'mcap',
        'relative_file_paths': [f.name for f in files],
        'duration': {'nanoseconds': end - start},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': total,
        'topics_with_message_count': list(topics.values()),
        'compression_format': '',
        'compression_mode': '',
        'files': [{'path': f.name, 'starting_time': {'nanoseconds_since_epoch': f.start_ns},
                   'duration': {'nanoseconds': f.end_ns - f.start_ns},
                   'message_count': sum(f.counts.values())} for f in files],
        'custom_data': {},
        'ros_distro': ROS_DISTRO,
    }}


def _mcap_files(bag: Path) -> list[Path]:
    if not bag.is_dir():
        raise BagError(f'no such bag directory: {bag}' if not bag.exists() else
                       f'{bag} is not a directory (reindex takes the bag directory)')
    files = sorted(bag.glob('*.mcap'), key=_natural)
    if not files:
        raise BagError(f'{bag} holds no .mcap file (reindex reads MCAP bags)')
    return files


def reindex(bag: Path) -> list[str]:
    """Reindex ``bag``; return what was done, one line per file and one for metadata.yaml."""
    import yaml
    files = _mcap_files(bag)
    check = mcap_tools().check
    checked = [check(f) for f in files]
    for c in checked:
        if not c.whole and not c.kept:
            reason = f' ({c.problems[0]})' if c.problems else ''
            raise BagError(f'{c.path.name} holds no intact message: nothing to recover{reason}')
    meta = bag / 'metadata.yaml'
    kept = [c.path.with_name(c.path.name + KEPT) for c in checked if not c.whole]
    if meta.exists():
        kept.append(meta.with_name(meta.name + KEPT))
    for path in kept:
        if path.exists():
            raise BagError(f'{path} exists: reindex keeps the original of a file it rewrites '
                           'there; move it away first')
    lines, summaries = [], []
    for c in checked:
        if c.whole:
            done = c
        else:
            new = c.path.with_name(c.path.name + '.tmp')
            new.unlink(missing_ok=True)
            rewrite(c, new)
            os.replace(c.path, c.path.with_name(c.path.name + KEPT))
            os.replace(new, c.path)
            done = check(c.path)
        counts, start, end = _messages_of(done)
        n = sum(counts.values())
        summaries.append(FileSummary(c.path.name, done, counts, start, end, not c.whole))
        if c.whole:
            lines.append(f'{c.path.name}: whole, {n} messages, kept as it is')
        else:
            why = '; '.join(c.problems) or f'{c.path.name}: fewer messages than its summary'
            lines.append(f'{why}; its {n} intact messages written again, the original kept as '
                         f'{c.path.name}{KEPT}')
    if meta.exists():
        os.replace(meta, meta.with_name(meta.name + KEPT))
    tmp = meta.with_name(meta.name + '.tmp')
    tmp.write_text(yaml.safe_dump(metadata(summaries), sort_keys=False))
    os.replace(tmp, meta)
    total = sum(sum(s.counts.values()) for s in summaries)
    topics = len({c.topic for s in summaries for c in s.checked.channels.values()})
    lines.append(f'{meta}: {len(summaries)} file(s), {topics} topics, {total} messages')
    return lines


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', metavar='BAG_DIR',
                        help='a bag directory with .mcap files (metadata.yaml may be missing)')


def main(args: argparse.Namespace) -> int:
    """``planar_arm reindex``; BagError / OSError reach cli.main as exit code 2."""
    from planar_arm_sim.errors import EXIT_OK
    for line in reindex(Path(args.bag)):
        print(line)
    return EXIT_OK
