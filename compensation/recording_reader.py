"""Read an MCAP recording past its damaged chunks, saying exactly which byte and time spans are lost.

mcap's readers stop at the first bad record (a chunk failing its CRC, a length running past the
end), so one damaged chunk hid the rest of a recording. A recording is many small chunks, and one
bad chunk must cost that chunk only. This reader walks the data section with mcap's own record
classes, strictly (a record must fill its length exactly), checks every chunk's CRC and every
message index against its chunk, and steps over whatever does not check out: to the next chunk the
summary's chunk index lists when the summary passes its CRC, else to the next offset where a whole
chunk with a good CRC starts. The data section CRC (DataEnd) then tells whether the records that
carry no CRC of their own (header, metadata) are as written.
"""

import io
import mmap
import struct
import zlib
from collections.abc import Collection, Iterator
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Literal

import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)
from mcap.summary import Summary

from compensation.mcap_records import COMPRESSIONS, MAGIC, RECORD_HEAD, RECORDS, decompress
from compensation.schema import CHANNEL_IDS, LEGACY_RECORDER_LIBRARY, RECORDER_LIBRARY, channel_encoding

_HEAD = RECORD_HEAD
_FOOTER_BODY = 20            # summary_start, summary_offset_start (8 bytes each), summary_crc (4)
_CHUNK_FIXED = 8 + 8 + 8 + 4 + 4 + 8   # chunk body around its compression name and data, bytes
_MAX_CHUNK_BYTES = 1 << 31   # an uncompressed size beyond this is a damaged length, bytes
_RELEASE_BYTES = 16 << 20   # mapped file bytes read before they are handed back to the OS
_DONTNEED = getattr(mmap, "MADV_DONTNEED", None)   # Linux and the BSDs; elsewhere pages stay mapped
_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")   # channel_id, sequence, log_time, publish_time
# a message record after its opcode: its length and the head above, packed (30 bytes)
_MESSAGE_FIELDS = np.dtype([("length", "<u8"), ("channel_id", "<u2"), ("sequence", "<u4"), ("log_time", "<u8"),
                            ("publish_time", "<u8")])
_MESSAGE = int(Opcode.MESSAGE)   # a plain int: compared once per record of every chunk
# The records each part of a file may hold: messages only inside chunks (the recorder writes no others).
_DATA_RECORDS = {op: RECORDS[op] for op in (Opcode.HEADER, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.CHUNK,
                                             Opcode.MESSAGE_INDEX, Opcode.ATTACHMENT, Opcode.METADATA,
                                             Opcode.DATA_END)}
_SUMMARY_RECORDS = {op: RECORDS[op] for op in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.STATISTICS, Opcode.CHUNK_INDEX,
                                                Opcode.ATTACHMENT_INDEX, Opcode.METADATA_INDEX,
                                                Opcode.SUMMARY_OFFSET)}

Lost = Literal["messages", "metadata", "attachment", "nothing"]


class NotARecording(ValueError):
    """The file is no MCAP recording at all (no magic and no header record)."""


@dataclass(frozen=True)
class DamagedSpan:
    """Bytes [first_byte, end_byte) that could not be used, and what was lost with them."""

    first_byte: int
    end_byte: int
    reason: str
    lost: Lost            # messages: a chunk's messages; metadata: its values cannot be trusted
    start_ns: int | None = None   # bench time of the messages lost (log time, ns since epoch), when known
    end_ns: int | None = None

    def describe(self) -> str:
        where = f"bytes {self.first_byte}..{self.end_byte} ({self.end_byte - self.first_byte} bytes): {self.reason}"
        if self.lost == "messages":
            return f"{where}; lost: the messages of {_time_span(self.start_ns, self.end_ns)}"
        if self.lost == "metadata":
            return f"{where}; the header and metadata (unit, gyro pulse weight, site) cannot be trusted"
        return f"{where}; no message lost" + (" (an attachment copy is)" if self.lost == "attachment" else "")

    def as_dict(self) -> dict:
        return {"first_byte": self.first_byte, "end_byte": self.end_byte, "reason": self.reason,
                "lost": self.lost, "start_ns": self.start_ns, "end_ns": self.end_ns}


def _utc(ns: int) -> str:
    return datetime.fromtimestamp(ns / 1e9, UTC).strftime("%Y-%m-%d %H:%M:%S.%f")[:-3]


def _time_span(start_ns: int | None, end_ns: int | None) -> str:
    if start_ns is None and end_ns is None:
        return "unknown bench time"
    if end_ns is None:
        return f"bench time after {_utc(start_ns)} UTC"
    if start_ns is None:
        return f"bench time before {_utc(end_ns)} UTC"
    return f"bench time {_utc(start_ns)} to {_utc(end_ns)} UTC ({(end_ns - start_ns) / 1e9:.1f} s)"


class _Bad(Exception):
    """A record that does not check out; `chunk` carries its header when it framed as a chunk."""

    def __init__(self, reason: str, frame_end: int | None = None, chunk: Chunk | None = None):
        super().__init__(reason)
        self.reason, self.frame_end, self.chunk = reason, frame_end, chunk


class _Exact(io.BytesIO):
    """A record body: a read past its end is an error, never a short read."""

    def read(self, size: int | None = -1) -> bytes:
        data = super().read(size)
        if size is not None and size >= 0 and len(data) != size:
            raise EOFError(f"a field of {size} bytes runs past the record's end")
        return data


def _parse(allowed: dict, opcode: int, body: bytes):
    """The record of `opcode` in `body`, which it must fill exactly; only the kinds `allowed` there."""
    if opcode not in allowed:
        raise _Bad(f"unexpected record (opcode 0x{opcode:02x})")
    if opcode == Opcode.MESSAGE_INDEX:
        return _message_index(body)
    stream = ReadDataStream(_Exact(body))
    try:
        record = allowed[opcode].read(stream)
    except (McapError, EOFError, struct.error, ValueError) as failure:
        raise _Bad(f"{Opcode(opcode).name.lower()} record does not parse ({failure})") from failure
    if stream.count != len(body):
        raise _Bad(f"{Opcode(opcode).name.lower()} record is {len(body)} bytes, its fields {stream.count}")
    return record


@dataclass(frozen=True)
class _ChannelIndex:
    """A message index record: its channel and its (log time, offset) pairs, sorted."""

    channel_id: int
    pairs: np.ndarray   # shape (entries, 2), uint64


def _message_index(body: bytes) -> _ChannelIndex:
    """A message index, its (log time, offset) pairs unpacked at once (one index per channel and chunk)."""
    if len(body) < 6:
        raise _Bad(f"message_index record is {len(body)} bytes, shorter than its head")
    channel_id, records_length = struct.unpack_from("<HI", body)
    if records_length != len(body) - 6 or records_length % 16:
        raise _Bad(f"message_index record is {len(body)} bytes, its entries {records_length}")
    return _ChannelIndex(channel_id, _sorted_pairs(np.frombuffer(body, "<u8", offset=6).reshape(-1, 2)))


def _sorted_pairs(pairs: np.ndarray) -> np.ndarray:
    """(log time, offset) rows in the order sorted() gives their tuples."""
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


class _ChunkMessages:
    """A checked chunk's messages as columns: record offset in the chunk's data, the fixed head's
    fields and the record's end. A Message object is made only for a message handed on, and a
    channel's (log time, offset) pairs are sorted once for its message index."""

    def __init__(self, data: bytes, starts: list[int]):
        self.data = data
        offsets = np.array(starts, dtype=np.int64)
        self.inner = offsets.astype(np.uint64)
        heads = np.frombuffer(data, np.uint8)[offsets[:, None] + 1 + np.arange(_MESSAGE_FIELDS.itemsize)]
        fields = np.ascontiguousarray(heads).view(_MESSAGE_FIELDS)[:, 0] if len(starts) else \
            np.zeros(0, _MESSAGE_FIELDS)
        self.end = offsets + _HEAD + fields["length"].astype(np.int64)
        self.channel_id, self.sequence = fields["channel_id"], fields["sequence"]
        self.log_time, self.publish_time = fields["log_time"], fields["publish_time"]
        self._held: dict[int, np.ndarray] | None = None

    def held(self, channel_id: int) -> np.ndarray:
        """The channel's (log time, offset) pairs, sorted, as its message index must list them."""
        if self._held is None:
            order = np.lexsort((self.inner, self.log_time, self.channel_id))
            channels = self.channel_id[order]
            pairs = np.column_stack((self.log_time[order], self.inner[order]))
            firsts = np.flatnonzero(np.r_[True, channels[1:] != channels[:-1]]) if len(order) else []
            bounds = [*firsts, len(order)]
            self._held = {int(channels[a]): pairs[a:b] for a, b in zip(bounds, bounds[1:], strict=False)}
        return self._held.get(channel_id, np.zeros((0, 2), np.uint64))

    def messages(self, rows: np.ndarray | slice = slice(None)) -> Iterator[Message]:
        """The messages at `rows`, in chunk order."""
        data = self.data
        for channel_id, sequence, log_time, publish_time, start, end in zip(
                self.channel_id[rows].tolist(), self.sequence[rows].tolist(), self.log_time[rows].tolist(),
                self.publish_time[rows].tolist(), self.inner[rows].tolist(), self.end[rows].tolist(), strict=True):
            yield Message(channel_id=channel_id, log_time=log_time, publish_time=publish_time, sequence=sequence,
                          data=data[start + _HEAD + _MESSAGE_HEAD.size:end])


def _chunk_records(data: bytes) -> tuple[_ChunkMessages, list[Schema | Channel]]:
    """The messages and the schema and channel records of a chunk's data whose CRC checked out. The
    walk only frames records; the messages' fixed 22-byte heads are unpacked for the whole chunk at
    once: a long recording holds millions of messages."""
    starts, defined, pos, size = [], [], 0, len(data)
    unpack = _RECORD_HEAD.unpack_from
    while pos < size:
        if pos + _HEAD > size:
            raise _Bad(f"a record header at {pos} inside runs past its end ({size})")
        opcode, length = unpack(data, pos)
        end = pos + _HEAD + length
        if end > size:
            raise _Bad(f"a record of {length} bytes at {pos} inside runs past its end ({size})")
        if opcode == _MESSAGE:
            if length < _MESSAGE_HEAD.size:
                raise _Bad(f"a message record at {pos} inside is {length} bytes, shorter than its head")
            starts.append(pos)
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            defined.append(_parse(_DATA_RECORDS, opcode, data[pos + _HEAD:end]))
        pos = end
    return _ChunkMessages(data, starts), defined


@dataclass(frozen=True)
class _GoodChunk:
    """Where a good chunk was and the log times it held (ns): what stepping over damage needs."""

    offset: int
    start_ns: int
    end_ns: int


class RecordingReader:
    """One pass over a recording: `records()` yields its metadata, attachments and the messages of
    every good chunk in file order; then `damage` lists what could not be read, `cut` the tail of
    a file that a crash left without its summary and footer."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        with open(self.path, "rb") as f:
            self.size = f.seek(0, io.SEEK_END)
            self._buf = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) if self.size else b""
        self.header: Header | None = None
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.statistics: Statistics | None = None
        self.damage: list[DamagedSpan] = []
        self.cut: DamagedSpan | None = None
        self.unattributed = 0      # messages of good chunks whose channel was defined in a lost one
        self.named_by_contract: list[str] = []   # topics whose definitions were lost, named by schema.py
        self._check_magic()
        self.finished, self._limit, self._summary = self._read_footer()
        if self._summary is not None:
            self.schemas.update(self._summary.schemas)
            self.channels.update(self._summary.channels)
            self.statistics = self._summary.statistics
        self._index = sorted(self._summary.chunk_indexes, key=lambda c: c.chunk_start_offset) \
            if self._summary else []
        self._good_chunks: list[_GoodChunk] = []
        self._released = 0         # mapped bytes below this are handed back (`_release`)

    def close(self) -> None:
        if isinstance(self._buf, mmap.mmap):
            self._buf.close()

    def __enter__(self) -> "RecordingReader":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def lost_messages(self) -> list[DamagedSpan]:
        """The damaged spans that took messages with them."""
        return [d for d in self.damage if d.lost == "messages"]

    @property
    def metadata_trusted(self) -> bool:
        return not any(d.lost == "metadata" for d in self.damage)

    def _release(self, upto: int) -> None:
        """Hand the mapped pages read so far back to the OS every _RELEASE_BYTES: they stay in the page
        cache, but would count as this process's memory, as much as the file for a long recording."""
        if upto - self._released >= _RELEASE_BYTES:
            self._drop(self._released, upto)
            self._released = upto

    def _drop(self, start: int, end: int) -> None:
        """Unmap the pages of [start, end) from memory; read again, they come back from the file."""
        if isinstance(self._buf, mmap.mmap) and _DONTNEED is not None:
            first = start - start % mmap.PAGESIZE
            self._buf.madvise(_DONTNEED, first, end - first)

    # --- the ends of the file --------------------------------------------------------------------

    def _check_magic(self) -> None:
        buf = self._buf
        if buf[:len(MAGIC)] == MAGIC:
            return
        try:
            opcode, body, _ = self._frame(len(MAGIC), self.size)
            self.header = _parse(_DATA_RECORDS, opcode, body) if opcode == Opcode.HEADER else None
        except _Bad:
            self.header = None
        if self.header is None:
            raise NotARecording(f"{self.path}: not an MCAP file (no MCAP magic and no header record)")
        self._add(DamagedSpan(0, len(MAGIC), "the opening MCAP magic is damaged", "nothing"))

    def _read_footer(self) -> tuple[bool, int, Summary | None]:
        """(finished, end of the data section to walk, the summary if it checks out)."""
        buf, size = self._buf, self.size
        at = size - len(MAGIC) - _HEAD - _FOOTER_BODY
        if at < len(MAGIC) or struct.unpack_from("<BQ", buf, at) != (Opcode.FOOTER, _FOOTER_BODY):
            return False, size, None
        if buf[size - len(MAGIC):] != MAGIC:
            self._add(DamagedSpan(size - len(MAGIC), size, "the closing MCAP magic is damaged", "nothing"))
        footer = Footer.read(ReadDataStream(_Exact(buf[at + _HEAD:at + _HEAD + _FOOTER_BODY])))
        if footer.summary_start == 0:
            return True, at, None
        crc_end = at + _HEAD + _FOOTER_BODY - 4   # the summary CRC covers the footer but its own field
        start = footer.summary_start
        placed = len(MAGIC) < start <= at
        if not placed or (footer.summary_crc and zlib.crc32(buf[start:crc_end]) != footer.summary_crc):
            first = start if placed else at
            self._add(DamagedSpan(first, size, "the summary or footer fails its CRC: chunks found by scanning",
                                  "nothing"))
            return True, at, None
        summary = Summary()
        try:
            pos = start
            while pos < at:
                opcode, body, pos = self._frame(pos, at)
                record = _parse(_SUMMARY_RECORDS, opcode, body)
                if isinstance(record, Statistics):
                    summary.statistics = record
                elif isinstance(record, Schema):
                    summary.schemas[record.id] = record
                elif isinstance(record, Channel):
                    summary.channels[record.id] = record
                elif isinstance(record, ChunkIndex):
                    summary.chunk_indexes.append(record)
                elif isinstance(record, AttachmentIndex):
                    summary.attachment_indexes.append(record)
                elif isinstance(record, MetadataIndex):
                    summary.metadata_indexes.append(record)
        except _Bad as bad:
            self._add(DamagedSpan(start, size, f"the summary does not parse ({bad.reason})", "nothing"))
            return True, at, None
        return True, start, summary

    def _frame(self, pos: int, end: int) -> tuple[int, bytes, int]:
        """(opcode, body, next offset) of the record at `pos`, which must end by `end`."""
        if pos + _HEAD > end:
            raise _Bad(f"a record header at {pos} runs past the end ({end})")
        opcode, length = struct.unpack_from("<BQ", self._buf, pos)
        if length > end - pos - _HEAD:
            raise _Bad(f"a record of {length} bytes at {pos} runs past the end ({end})")
        return opcode, self._buf[pos + _HEAD:pos + _HEAD + length], pos + _HEAD + length

    # --- the data section ------------------------------------------------------------------------

    def records(self, topics: Collection[str] | None = None) -> Iterator[Metadata | Attachment | Message]:
        """Metadata, attachments and messages in file order; see the class docstring. With `topics`, only
        the messages on those topics: the others are checked alike but never made into Message objects
        (a recording's /gyro/rate alone is millions of messages the loader does not read)."""
        pos, last = len(MAGIC), None
        seen_metadata: set[int] = set()
        seen_attachments: set[int] = set()
        while pos < self._limit:
            self._release(pos)
            frame_end = None
            try:
                opcode, body, frame_end = self._frame(pos, self._limit)
                record = _parse(_DATA_RECORDS, opcode, body)
                if isinstance(record, Chunk):
                    last = self._open(pos, record, frame_end)
                    yield from self._messages_of(last, topics)
                elif isinstance(record, _ChannelIndex):
                    self._check_index(pos, frame_end, record, last)
                    pos = frame_end
                    continue
                elif isinstance(record, DataEnd):
                    self._check_data_crc(pos, record)
                    if not self.finished:
                        self.cut = DamagedSpan(frame_end, self.size, "the summary and footer are cut short",
                                               "nothing")
                    break
                elif isinstance(record, Attachment):
                    self._check_attachment(pos, body, record)
                    seen_attachments.add(pos)
                    yield record
                elif isinstance(record, Metadata):
                    seen_metadata.add(pos)
                    yield record
                else:
                    self._define(record)
            except _Bad as bad:
                pos = self._step_over(pos, bad.frame_end or frame_end, bad)
                last = None
                continue
            if not isinstance(record, Chunk):
                last = None
            pos = frame_end
        self._check_index_covered()
        yield from self._indexed_leftovers(seen_metadata, seen_attachments)

    def _define(self, record: Header | Schema | Channel) -> None:
        if isinstance(record, Header):
            self.header = self.header or record
            return
        known = self.schemas if isinstance(record, Schema) else self.channels
        if known.setdefault(record.id, record) != record:
            raise _Bad(f"a second, different {type(record).__name__.lower()} record with id {record.id}")

    def _open(self, pos: int, chunk: Chunk, frame_end: int) -> _ChunkMessages:
        """The chunk's messages, once its size, CRC and inner records check out."""
        if chunk.compression not in COMPRESSIONS or chunk.uncompressed_size > _MAX_CHUNK_BYTES:
            raise _Bad(f"chunk header names compression {chunk.compression[:16]!r} and "
                       f"{chunk.uncompressed_size} bytes", frame_end, chunk)
        try:
            data = decompress(chunk)
        except (zstandard.ZstdError, RuntimeError, ValueError) as failure:
            raise _Bad(f"chunk does not decompress ({failure})", frame_end, chunk) from failure
        if len(data) != chunk.uncompressed_size:
            raise _Bad(f"chunk holds {len(data)} bytes, its header says {chunk.uncompressed_size}", frame_end, chunk)
        if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
            raise _Bad("chunk fails its CRC", frame_end, chunk)
        try:
            messages, defined = _chunk_records(data)
        except _Bad as bad:
            raise _Bad(f"chunk content does not parse ({bad.reason})", frame_end, chunk) from bad
        for record in defined:
            self._define(record)
        indexed = self._indexed_at(pos)
        if indexed is not None and (indexed.chunk_length, indexed.message_start_time, indexed.message_end_time,
                                    indexed.uncompressed_size) != (frame_end - pos, chunk.message_start_time,
                                                                   chunk.message_end_time, chunk.uncompressed_size):
            self._add(DamagedSpan(pos, pos + _HEAD + _CHUNK_FIXED, "chunk header differs from its index entry "
                                  "(its messages check out)", "nothing"))
        self._good_chunks.append(_GoodChunk(pos, chunk.message_start_time, chunk.message_end_time))
        return messages

    def _messages_of(self, chunk: _ChunkMessages, topics: Collection[str] | None) -> Iterator[Message]:
        """The chunk's messages on `topics` (all when None); every message is attributed to its channel
        (or counted as unattributed) whatever its topic, in chunk order."""
        present = np.flatnonzero(np.bincount(chunk.channel_id)).tolist()   # sorted, as np.unique but cheap
        if all(c in self.channels for c in present):   # every channel defined: none to name or leave out
            wanted = [c for c in present if topics is None or self.channels[c].topic in topics]
            yield from chunk.messages(slice(None) if wanted == present else np.isin(chunk.channel_id, wanted))
            return
        for row, channel_id in enumerate(chunk.channel_id.tolist()):
            if not (channel_id in self.channels or self._name_by_contract(channel_id)):
                self.unattributed += 1
            elif topics is None or self.channels[channel_id].topic in topics:
                yield from chunk.messages(slice(row, row + 1))

    def _name_by_contract(self, channel_id: int) -> bool:
        """Define a channel of the recorder's files from the recording contract (compensation/schema.py)
        when the chunk that defined it is lost; whether it could."""
        topic = next((t for t, number in CHANNEL_IDS.items() if number == channel_id), None)
        contracts = (RECORDER_LIBRARY, LEGACY_RECORDER_LIBRARY)
        if topic is None or self.header is None or self.header.library not in contracts:
            return False
        encoding = channel_encoding(topic, self.header.library)
        self.schemas.setdefault(channel_id, Schema(id=channel_id, name=encoding.schema_name,
                                                   encoding=encoding.schema_encoding, data=encoding.schema_data))
        self.channels[channel_id] = Channel(id=channel_id, topic=topic, message_encoding=encoding.message_encoding,
                                            metadata={}, schema_id=channel_id)
        self.named_by_contract.append(topic)
        return True

    def _check_index(self, pos: int, end: int, index: _ChannelIndex, chunk: _ChunkMessages | None) -> None:
        """A message index must list exactly its channel's messages of the chunk before it (one after
        a damaged chunk belongs to that chunk's loss)."""
        if chunk is None:
            return
        if not np.array_equal(index.pairs, chunk.held(index.channel_id)):
            self._add(DamagedSpan(pos, end, f"message index of channel {index.channel_id} does not match its "
                                  "chunk (the chunk checks out)", "nothing"))

    def _check_attachment(self, pos: int, body: memoryview, attachment: Attachment) -> None:
        stored = struct.unpack_from("<I", body, len(body) - 4)[0]
        if stored and stored != zlib.crc32(body[:-4]):
            self._add(DamagedSpan(pos, pos + _HEAD + len(body), f"attachment {attachment.name!r} fails its CRC",
                                  "attachment"))

    def _check_data_crc(self, pos: int, data_end: DataEnd) -> None:
        """With every chunk, index and attachment checked, a data section CRC that still fails points
        at the records that have no CRC of their own: the header and the metadata."""
        crc = 0
        for block in range(0, pos, _RELEASE_BYTES):
            crc = zlib.crc32(self._buf[block:min(block + _RELEASE_BYTES, pos)], crc)
            self._drop(block, min(block + _RELEASE_BYTES, pos))
        if not data_end.data_section_crc or crc == data_end.data_section_crc:
            return
        if any(d.first_byte < pos for d in self.damage):
            return   # explained by the damage found
        first_chunk = min([c.offset for c in self._good_chunks] or [pos])
        self._add(DamagedSpan(len(MAGIC), first_chunk, "the data section fails its CRC while every chunk, message "
                              "index and attachment checks out (or the DataEnd CRC itself is damaged)", "metadata"))

    # --- stepping over damage --------------------------------------------------------------------

    def _step_over(self, pos: int, frame_end: int | None, bad: _Bad) -> int:
        """Record the damage at `pos`; returns where reading resumes: right after the bad record when
        its length ends before the next good chunk (a wrong length then only costs another step), else
        at that chunk."""
        next_chunk, next_ns = self._next_chunk(pos)
        if frame_end is None and next_chunk >= self._limit and not self.finished:
            self.cut = DamagedSpan(pos, self.size, "no whole record from here to the end of a file without "
                                   "summary and footer (cut short)", "messages", self._last_good_ns(), None)
            return self.size
        resume = frame_end if frame_end is not None and frame_end <= next_chunk else next_chunk
        self._add(self._damage(pos, resume, bad, next_ns))
        return resume

    def _damage(self, pos: int, end: int, bad: _Bad, next_ns: int | None) -> DamagedSpan:
        lost = [c for c in self._index if pos <= c.chunk_start_offset < end]
        if lost:
            return DamagedSpan(pos, end, bad.reason, "messages", min(c.message_start_time for c in lost),
                               max(c.message_end_time for c in lost))
        if self._index:
            return DamagedSpan(pos, end, bad.reason, "nothing")   # the index lists no chunk here
        if bad.chunk is not None and bad.chunk.message_start_time <= bad.chunk.message_end_time:
            return DamagedSpan(pos, end, bad.reason, "messages", bad.chunk.message_start_time,
                               bad.chunk.message_end_time)
        return DamagedSpan(pos, end, bad.reason, "messages", self._last_good_ns(), next_ns)

    def _next_chunk(self, pos: int) -> tuple[int, int | None]:
        """Offset (and first log time) of the next chunk after `pos`: from the index, else the next
        offset where a whole chunk with a good CRC starts; the end of the data when there is none."""
        if self._summary is not None:
            after = [c for c in self._index if c.chunk_start_offset > pos]
            return (after[0].chunk_start_offset, after[0].message_start_time) if after else (self._limit, None)
        candidate = pos
        while (candidate := self._buf.find(bytes([Opcode.CHUNK]), candidate + 1, self._limit)) >= 0:
            chunk = self._whole_chunk_at(candidate)
            if chunk is not None:
                return candidate, chunk.message_start_time
        return self._limit, None

    def _whole_chunk_at(self, pos: int) -> Chunk | None:
        """The chunk starting at `pos` if one whole, good chunk does (cheap structural test first)."""
        if pos + _HEAD + _CHUNK_FIXED + 4 > self._limit:
            return None
        length = struct.unpack_from("<Q", self._buf, pos + 1)[0]
        name_length = struct.unpack_from("<I", self._buf, pos + _HEAD + 28)[0]
        if name_length > 4 or length < _CHUNK_FIXED + name_length or pos + _HEAD + length > self._limit:
            return None
        data_length = struct.unpack_from("<Q", self._buf, pos + _HEAD + 32 + name_length)[0]
        if _CHUNK_FIXED + name_length + data_length != length:
            return None
        try:
            opcode, body, end = self._frame(pos, self._limit)
            chunk = _parse(_DATA_RECORDS, opcode, body)
            data = decompress(chunk)
        except (_Bad, zstandard.ZstdError, RuntimeError, ValueError):
            return None
        good = len(data) == chunk.uncompressed_size and chunk.uncompressed_crc == zlib.crc32(data)
        return chunk if good else None

    def _last_good_ns(self) -> int | None:
        return self._good_chunks[-1].end_ns if self._good_chunks else None

    def _indexed_at(self, pos: int) -> ChunkIndex | None:
        return next((c for c in self._index if c.chunk_start_offset == pos), None)

    def _check_index_covered(self) -> None:
        """Every chunk the index lists was read or lies in a damaged span (a safety net)."""
        read = {c.offset for c in self._good_chunks}
        for c in self._index:
            covered = any(d.first_byte <= c.chunk_start_offset < d.end_byte for d in self.damage)
            if c.chunk_start_offset not in read and not covered:
                self._add(DamagedSpan(c.chunk_start_offset, c.chunk_start_offset + c.chunk_length,
                                      "chunk listed in the index was not reached", "messages",
                                      c.message_start_time, c.message_end_time))

    def _indexed_leftovers(self, metadata: set[int], attachments: set[int]) -> Iterator[Metadata | Attachment]:
        """Metadata and attachments the summary indexes but the walk stepped over with a damaged span."""
        if self._summary is None:
            return
        wanted = [(i.offset, Opcode.METADATA, i.name) for i in self._summary.metadata_indexes
                  if i.offset not in metadata]
        wanted += [(i.offset, Opcode.ATTACHMENT, i.name) for i in self._summary.attachment_indexes
                   if i.offset not in attachments]
        for offset, kind, name in sorted(wanted):
            try:
                opcode, body, _ = self._frame(offset, self._limit)
                record = _parse(_DATA_RECORDS, opcode, body) if opcode == kind else None
            except _Bad:
                record = None
            if record is None or record.name != name:
                self._add(DamagedSpan(offset, offset + _HEAD, f"{kind.name.lower()} record {name!r} listed in the "
                                      "summary is unreadable", "metadata" if kind == Opcode.METADATA else "attachment"))
                continue
            if isinstance(record, Attachment):
                self._check_attachment(offset, body, record)
            yield record

    def _add(self, span: DamagedSpan) -> None:
        """Add a span, merged with the one it continues."""
        if self.damage and self.damage[-1].end_byte == span.first_byte and self.damage[-1].lost == span.lost:
            before = self.damage[-1]
            starts = [t for t in (before.start_ns, span.start_ns) if t is not None]
            ends = [t for t in (before.end_ns, span.end_ns) if t is not None]
            self.damage[-1] = replace(before, end_byte=span.end_byte, start_ns=min(starts, default=None),
                                      end_ns=max(ends, default=None))
            return
        self.damage.append(span)
