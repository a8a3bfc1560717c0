"""The recorder's bag writer: rosbags' ``Writer``, writing what rosbag2 on Jazzy writes.

rosbags writes ``ros_distro: rosbags`` and gives an MCAP channel only ``offered_qos_profiles``.
rosbag2 on Jazzy writes its distribution's name (metadata.yaml, the MCAP ``rosbag2`` metadata
record, sqlite3's ``schema`` table), and its MCAP storage gives every channel the keys
``offered_qos_profiles`` and ``topic_type_hash`` (``MCAPStorage::create_topic`` in
rosbag2_storage_mcap/src/mcap_storage.cpp). The storages here are rosbags' own, with those
differences; ``Writer.STORAGE_PLUGINS`` is the class attribute rosbags picks a storage from.
"""

from __future__ import annotations

from io import BytesIO
from pathlib import Path
from typing import Any

from rosbags.interfaces import Connection
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import Channel, McapWriter, write_channel, write_string
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
import yaml

BAG_VERSION = 9  # the metadata version rosbag2 writes on Jazzy
ROS_DISTRO = 'jazzy'
INFO_KEY = 'rosbag2_bagfile_information'  # metadata.yaml's one top-level key


def with_distro(text: str) -> str:
    """Return serialized bag metadata (whole metadata.yaml or its inner map) naming Jazzy."""
    data: dict[str, Any] = yaml.safe_load(text)
    (data[INFO_KEY] if INFO_KEY in data else data)['ros_distro'] = ROS_DISTRO
    out = yaml.safe_dump(data, default_flow_style=False, sort_keys=False)
    return out if text.endswith('\n') else out.strip()


class JazzyMcapWriter(McapWriter):
    """rosbags' MCAP storage; each channel also carries ``topic_type_hash``, as rosbag2's."""

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        metadata = BytesIO()  # an MCAP map<string, string>: key, value, key, value
        for text in ('offered_qos_profiles', offered_qos_profiles,
                     'topic_type_hash', connection.digest):
            write_string(metadata, text)
        self.channels.append(Channel(connection.id, connection.msgtype, connection.topic,
                                     connection.ext.serialization_format, metadata.getvalue()))
        self.channel_stats[connection.id] = 0
        write_channel(self.chunk.bio, self.channels[-1], self.schemas)

    def close(self, version: int, metadata: str) -> None:
        super().close(version, with_distro(metadata))


class JazzySqlite3Writer(Sqlite3Writer):
    """rosbags' sqlite3 storage, its ``schema`` table naming Jazzy."""

    def __init__(self, path: Path, compression: Any) -> None:
        super().__init__(path, compression)
        self.cursor.execute('UPDATE schema SET ros_distro = ?', (ROS_DISTRO,))

    def close(self, version: int, metadata: str) -> None:
        super().close(version, with_distro(metadata))


class BagWriter(Writer):
    """A rosbag2 bag (metadata version 9) as rosbag2 on Jazzy writes it."""

    STORAGE_PLUGINS = {StoragePlugin.MCAP: JazzyMcapWriter,
                       StoragePlugin.SQLITE3: JazzySqlite3Writer}

    def __init__(self, path: str | Path, storage_plugin: StoragePlugin) -> None:
        super().__init__(path, version=BAG_VERSION, storage_plugin=storage_plugin)

    def close(self) -> None:
        super().close()
        tmp = self.metapath.with_suffix('.yaml.tmp')  # replaced whole, as rosbags writes it
        tmp.write_text(with_distro(self.metapath.read_text('utf8')), 'utf8')
        tmp.replace(self.metapath)
