"""What an MCAP file holds intact: its chunks checked against their checksums and indexes.

The check behind ``planar_arm analyze`` (a bag is analysed whole only when every message its
summary and metadata.yaml count is there, intact) and ``planar_arm reindex`` (a file cut off
or damaged is rewritten with its intact records). MCAP, rosbag2's default storage, is a
sequence of records; the messages sit in chunks, each followed by its message indexes (the
channel, log time and place of every message in it), and the summary at the end lists the
chunks, schemas and channels and counts the messages of each channel. The ``mcap`` library
parses the records; which of them are intact is decided here (rationale: docs/bags.md):

* A chunk whose checksum (CRC-32 of its records) fails is dropped whole: the damage can be
  anywhere in it. rosbag2's MCAP writer computes the checksum; rosbags' (the recorder's)
  writes 0, "none".
* Without a checksum a chunk's records are read in turn: each must be a schema, channel or
  message record that fits in the chunk, and a message must name a known channel. When they
  fit so to the chunk's end, all are intact (indexes that disagree are damaged themselves).
  Where one does not, the damage may have begun in the message before it, which is dropped
  too; the chunk is then read again with its indexes as a further check (each message where
  they list one of its channel, with that log time), and reading resumes at the first indexed
  message after the damage that checks out together with the record after it.
* A file without its footer (a writer killed before closing) keeps every record written
  whole; of a chunk cut off, the whole records, if it is not compressed.
"""

from __future__ import annotations

from bisect import bisect_right
from collections import Counter
from dataclasses import dataclass, field
from io import BytesIO
import os
from pathlib import Path
import struct
from typing import Any, BinaryIO, Iterator
import zlib

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Footer, Message, MessageIndex, Schema
from mcap.stream_reader import get_chunk_data_stream

from planar_arm_sim.errors import BagError

MAGIC = b'\x89MCAP0\r\n'
HEAD = struct.Struct('<BQ')  # every record: opcode, length of what follows
MESSAGE_HEAD = struct.Struct('<HIQ')  # a message record: channel, sequence, log time
MESSAGE_MIN = 22  # channel, sequence, log time, publish time
FOOTER_BYTES = HEAD.size + 20  # summary start, summary offset start, CRC
IN_CHUNKS = (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE)
IN_DATA = frozenset(IN_CHUNKS + (Opcode.CHUNK, Opcode.MESSAGE_INDEX, Opcode.ATTACHMENT,
                                 Opcode.METADATA, Opcode.DATA_END))


@dataclass
class ChunkCheck:
    """One chunk: where it is, the ranges of its records that are intact, what they hold."""

    number: int  # 1, 2, ... in file order
    offset: int  # of its record in the file
    length: int  # bytes of its record read (less than its length if the file is cut off)
    spans: list[tuple[int, int]]  # intact records: [start, end) in its uncompressed records
    kept: Counter = field(default_factory=Counter)  # intact messages per channel
    indexed: int | None = None  # messages its indexes list
    problem: str = ''  # what is wrong with it, if anything


@dataclass
class McapCheck:
    """One MCAP file: its channels, its chunks as checked, the intact messages per channel."""

    path: Path
    size: int
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    chunks: list[ChunkCheck] = field(default_factory=list)
    loose: list[int] = field(default_factory=list)  # intact message records outside chunks
    kept: Counter = field(default_factory=Counter)
    summary_counts: dict[int, int] | None = None  # its Statistics record, if readable
    problems: list[str] = field(default_factory=list)  # one line each, file-level first
    footer: bool = False  # the file ends with a footer: it was closed

    @property
    def whole(self) -> bool:
        """Closed, nothing damaged, every message its summary counts intact."""
        if not self.footer or self.problems:
            return False
        return self.summary_counts is None or all(
            self.kept[c] >= n for c, n in self.summary_counts.items())

    def msgtype(self, channel: Channel) -> str:
        schema = self.schemas.get(channel.schema_id)
        return schema.name if schema is not None else ''

    def messages(self) -> Iterator[tuple[Channel, Message]]:
        """Yield every intact message in file order, with its channel."""
        with self.path.open('rb') as f:
            for offset in self.loose:
                f.seek(offset)
                _, length = HEAD.unpack(f.read(HEAD.size))
                msg = Message.read(_stream(f.read(length)), length)
                yield self.channels[msg.channel_id], msg
            for chunk in self.chunks:
                if not chunk.spans:
                    continue
                f.seek(chunk.offset + HEAD.size)
                data = _records_of(Chunk.read(_stream(f.read(chunk.length))))
                for start, end in chunk.spans:
                    pos = start
                    while pos < end:
                        op, length = HEAD.unpack_from(data, pos)
                        body = pos + HEAD.size
                        if op == Opcode.MESSAGE:
                            msg = Message.read(_stream(data[body:body + length]), length)
                            yield self.channels[msg.channel_id], msg
                        pos = body + length


def _stream(data: bytes) -> ReadDataStream:
    return ReadDataStream(BytesIO(data))


def _records_of(chunk: Chunk) -> bytes:
    """Return a chunk's records, uncompressed (what its length says, or less if cut off)."""
    if not chunk.compression:
        return chunk.data
    stream, length = get_chunk_data_stream(chunk)
    return stream.read(length)


def check(path: str | Path) -> McapCheck:
    """Check an MCAP file; BagError if it is not one (no MCAP magic at its start)."""
    path = Path(path)
    with path.open('rb') as f:
        size = os.fstat(f.fileno()).st_size
        if f.read(len(MAGIC)) != MAGIC:
            raise BagError(f'{path} is not an MCAP file (it does not start with the MCAP '
                           'magic)')
        return _Scan(f, McapCheck(path, size)).run()


class _Scan:
    """Walk one file: by the summary's chunk index if it has one, else record by record."""

    def __init__(self, f: BinaryIO, out: McapCheck) -> None:
        self.f = f
        self.out = out
        self.unreadable_from: int | None = None  # where the records stopped making sense

    def read_at(self, offset: int, length: int) -> bytes:
        self.f.seek(offset)
        return self.f.read(length)

    def run(self) -> McapCheck:
        out = self.out
        head = self.read_at(len(MAGIC), HEAD.size)
        if len(head) == HEAD.size and head[0] != Opcode.HEADER:
            out.problems.append(f'{out.path.name}: no header record after the MCAP magic')
            return out
        data_start = len(MAGIC) + HEAD.size + (HEAD.unpack(head)[1] if head else 0)
        if len(head) < HEAD.size or data_start > out.size:
            out.problems.append(f'{out.path.name}: cut off at byte {out.size}, in its header')
            return out
        data_end, summary = self.footer_and_summary(data_start)
        if summary is not None:
            out.schemas.update(summary.schemas)
            out.channels.update(summary.channels)
            if summary.statistics is not None:
                out.summary_counts = dict(summary.statistics.channel_message_counts)
        if summary is not None and summary.chunk_indexes:
            self.by_chunk_index(summary.chunk_indexes, data_end)
        else:
            self.record_by_record(data_start, data_end)
        if not out.footer and self.unreadable_from is None:
            out.problems.insert(0, f'{out.path.name}: cut off at byte {out.size}, without '
                                'its summary and footer (a recording that was not closed)')
        elif not out.footer:
            out.problems.append(f'{out.path.name}: no footer at its end (byte {out.size}): no '
                                'summary to check it against')
        for c in out.chunks:
            out.kept.update(c.kept)
            if c.problem:
                out.problems.append(f'{out.path.name}: chunk {c.number} at byte {c.offset}: '
                                    f'{c.problem}')
        return out

    def footer_and_summary(self, data_start: int) -> tuple[int, Any]:
        """Return where the data section ends and the summary (None if none is readable)."""
        out = self.out
        if out.size < data_start + FOOTER_BYTES + len(MAGIC):
            return out.size, None
        tail = self.read_at(out.size - FOOTER_BYTES - len(MAGIC), FOOTER_BYTES + len(MAGIC))
        if not tail.endswith(MAGIC) or HEAD.unpack_from(tail) != (
                Opcode.FOOTER, FOOTER_BYTES - HEAD.size):
            return out.size, None
        footer = Footer.read(_stream(tail[HEAD.size:FOOTER_BYTES]))
        footer_at = out.size - len(tail)
        if not footer.summary_start:
            out.footer = True
            return footer_at, None
        if not data_start <= footer.summary_start <= footer_at:
            return out.size, None  # not a footer: bytes that happen to look like one
        out.footer = True
        try:
            self.f.seek(0)
            summary = SeekingReader(self.f).get_summary()
        except Exception as err:  # the library raises several types on garbage
            out.problems.append(f'{out.path.name}: its summary at byte {footer.summary_start} '
                                f'is unreadable ({_text(err)})')
            summary = None
        return footer.summary_start, summary

    def by_chunk_index(self, indexes: list[Any], data_end: int) -> None:
        for number, ci in enumerate(sorted(indexes, key=lambda c: c.chunk_start_offset), 1):
            record = self.read_at(ci.chunk_start_offset, ci.chunk_length)
            if (len(record) != ci.chunk_length or ci.chunk_start_offset + len(record) > data_end
                    or HEAD.unpack_from(record) != (Opcode.CHUNK, len(record) - HEAD.size)):
                self.out.chunks.append(ChunkCheck(
                    number, ci.chunk_start_offset, 0, [],
                    problem='no chunk record where the summary places it'))
                continue
            index: dict[int, list[tuple[int, int]]] | None = {}
            block_at = ci.chunk_start_offset + ci.chunk_length
            block = self.read_at(block_at, min(ci.message_index_length, data_end - block_at))
            for channel, offset in ci.message_index_offsets.items():
                entry = (self.message_index(block[offset - block_at:])
                         if 0 <= offset - block_at < len(block) else None)
                if entry is None or entry.channel_id != channel:
                    index = None
                    break
                index[channel] = entry.records
            self.chunk(number, ci.chunk_start_offset, record[HEAD.size:], index, cut=False)

    def message_index(self, data: bytes) -> MessageIndex | None:
        if len(data) < HEAD.size:
            return None
        op, length = HEAD.unpack_from(data)
        if op != Opcode.MESSAGE_INDEX or HEAD.size + length > len(data):
            return None
        try:
            return MessageIndex.read(_stream(data[HEAD.size:HEAD.size + length]))
        except Exception:  # a damaged index: the chunk is then read without it
            return None

    def record_by_record(self, pos: int, data_end: int) -> None:
        out = self.out
        pending: list[Any] | None = None  # a chunk waiting for the indexes after it
        number = 0
        while pos < data_end:
            head = self.read_at(pos, HEAD.size)
            if len(head) < HEAD.size:
                break  # cut off (said above)
            op, length = HEAD.unpack(head)
            end = pos + HEAD.size + length
            if op not in IN_DATA or (end > data_end and (out.footer or op != Opcode.CHUNK)):
                if out.footer or op not in IN_DATA:
                    what = (f'no MCAP record (opcode 0x{op:02x})' if op not in IN_DATA
                            else 'a record longer than the data section')
                    out.problems.append(f'{out.path.name}: at byte {pos} {what}: the '
                                        f'{data_end - pos} bytes from there are unreadable')
                    self.unreadable_from = pos
                break
            body = self.read_at(pos + HEAD.size, min(length, data_end - pos - HEAD.size))
            if op == Opcode.CHUNK:
                if pending is not None:
                    self.chunk(*pending)
                number += 1
                pending = [number, pos, body, {}, end > data_end]
            elif op == Opcode.MESSAGE_INDEX and pending is not None:
                entry = self.message_index(head + body)
                if entry is not None and pending[3] is not None:
                    pending[3][entry.channel_id] = entry.records
                elif entry is None:
                    pending[3] = None
            elif op in (Opcode.SCHEMA, Opcode.CHANNEL):
                self.register(self.definition(op, body))
            elif op == Opcode.MESSAGE and self.message_fits(head + body, 0, len(head) + len(body),
                                                            None) is not None:
                out.loose.append(pos)
                out.kept[MESSAGE_HEAD.unpack_from(body)[0]] += 1
            elif op == Opcode.DATA_END:
                break
            pos = end
        if pending is not None:
            self.chunk(*pending)

    @staticmethod
    def definition(op: int, body: bytes) -> Schema | Channel | None:
        """Parse a schema or channel record; None if it does not parse."""
        try:
            return Schema.read(_stream(body)) if op == Opcode.SCHEMA else Channel.read(
                _stream(body))
        except Exception:  # UnicodeDecodeError, struct.error, EndOfFile: not a definition
            return None

    def register(self, record: Schema | Channel | None) -> None:
        if isinstance(record, Schema):
            self.out.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self.out.channels.setdefault(record.id, record)

    def chunk(self, number: int, offset: int, body: bytes,
              index: dict[int, list[tuple[int, int]]] | None, cut: bool) -> None:
        found = ChunkCheck(number, offset, len(body), [])
        self.out.chunks.append(found)
        if index:
            found.indexed = sum(len(v) for v in index.values())
        try:
            chunk = Chunk.read(_stream(body))
        except Exception as err:  # a header that does not parse (or the file ends in it)
            if not cut:
                found.problem = f'its header is unreadable ({_text(err)})'
            return
        if cut and chunk.compression:
            return  # compressed and cut off: nothing of it is readable (the file is cut off)
        try:
            data = _records_of(chunk)
        except Exception as err:  # unknown compression, corrupt compressed data
            found.problem = f'it cannot be decompressed ({_text(err)})'
            return
        if not cut and len(data) != chunk.uncompressed_size:
            found.problem = (f'{len(data)} bytes of records where its header says '
                             f'{chunk.uncompressed_size}')
        elif not cut and chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
            found.problem = 'checksum mismatch (its records differ from what was written)'
            return
        # Records that fit one after the other to the chunk's end are intact whatever its
        # indexes (after it, damaged on their own) say; where they stop fitting, the indexes
        # check each record and say where to resume.
        damaged = self.intact_records(found, data, None, {}, cut)
        if not damaged and index and not cut and Counter(
                {c: len(v) for c, v in index.items() if v}) != found.kept:
            found.problem = 'its indexes do not list its records (which are read whole)'
        elif damaged and index:
            found.kept.clear()
            found.spans.clear()
            expected = {offset: (channel, t) for channel, entries in index.items()
                        for t, offset in entries}
            damaged = self.intact_records(found, data, expected, index, cut)
        if damaged and not found.problem:
            lost = '' if found.indexed is None else (
                f'{found.indexed - sum(found.kept.values())} of its {found.indexed} messages ')
            where = (f'byte {damaged[0] + offset + HEAD.size + 40 + len(chunk.compression)}'
                     if not chunk.compression else f'byte {damaged[0]} of its records')
            found.problem = f'{lost}unreadable (the damage begins near {where})'

    def message_fits(self, data: bytes, pos: int, n: int,
                     expected: dict[int, tuple[int, int]] | None,
                     indexed: Any = ()) -> int | None:
        """Return the end of the chunk record at ``pos`` if it checks out, else None."""
        if n - pos < HEAD.size:
            return None
        op, length = HEAD.unpack_from(data, pos)
        end = pos + HEAD.size + length
        if op not in IN_CHUNKS or end > n:
            return None
        if op != Opcode.MESSAGE:
            return end if self.definition(op, data[pos + HEAD.size:end]) is not None else None
        if length < MESSAGE_MIN:
            return None
        channel, _, log_time = MESSAGE_HEAD.unpack_from(data, pos + HEAD.size)
        if channel not in self.out.channels:
            return None
        if expected is not None and channel in indexed and expected.get(pos) != (channel,
                                                                                 log_time):
            return None
        return end

    def intact_records(self, found: ChunkCheck, data: bytes,
                       expected: dict[int, tuple[int, int]] | None,
                       indexed: dict[int, Any], cut: bool) -> list[int]:
        """Fill ``found`` with the intact records of ``data``; return where damage began."""
        n = len(data)
        resume = sorted(expected) if expected else []
        damaged: list[int] = []
        start = pos = 0
        last: int | None = None  # start of the message record before pos, in this span
        while pos < n:
            end = self.message_fits(data, pos, n, expected, indexed)
            if end is not None:
                if data[pos] == Opcode.MESSAGE:
                    found.kept[MESSAGE_HEAD.unpack_from(data, pos + HEAD.size)[0]] += 1
                    last = pos
                else:
                    self.register(self.definition(data[pos], data[pos + HEAD.size:end]))
                    last = None
                pos = end
                continue
            if cut and (n - pos < HEAD.size or pos + HEAD.size + HEAD.unpack_from(
                    data, pos)[1] > n):
                break  # the file is cut off in this record: the ones before are whole
            # the damage may have begun in the message before this record
            stop = pos
            if last is not None:
                found.kept[MESSAGE_HEAD.unpack_from(data, last + HEAD.size)[0]] -= 1
                stop = last
            if stop > start:
                found.spans.append((start, stop))
            damaged.append(stop)
            start = pos = next((p for p in resume[bisect_right(resume, pos):]
                                if self.resumes(data, p, n, expected, indexed)), n)
            last = None
        if pos > start:
            found.spans.append((start, pos))
        found.kept = +found.kept
        return damaged

    def resumes(self, data: bytes, pos: int, n: int, expected: Any, indexed: Any) -> bool:
        """Whether the message at ``pos`` and the record after it check out."""
        if pos >= n or data[pos] != Opcode.MESSAGE:
            return False
        end = self.message_fits(data, pos, n, expected, indexed)
        return end is not None and (end == n or self.message_fits(data, end, n, expected,
                                                                  indexed) is not None)


def _text(err: Exception) -> str:
    return ' '.join(str(err).split()) or type(err).__name__
