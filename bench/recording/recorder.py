"""The run recording: one MCAP file per segment, written by the gyro and the runner threads at once.

Layout follows `compensation/schema.py`: one channel per topic, JSON messages but for the
high-rate gyro samples, batched in binary blocks (`compensation/sample_block.py`), a 1 s
`/gyro/rate` companion derived here, metadata and attachments written at open. Chunks are
closed small and often (by size and by wall-clock age) and fsync'd, so a kill -9 or a power cut
loses at most the last few seconds; `bench.recording.recovery` rewrites such a file into a valid one.
A write that fails (disk full, file too large, I/O error) cuts the file back to its last fsync'd
chunk, so what is kept reads to its end, and raises RecordingFailed.
"""

import json
import logging
import os
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from types import TracebackType

import numpy as np
from mcap.writer import CompressionType, Writer

from compensation import sample_block
from compensation.schema import EVENT_KINDS, META_GYRO, PROFILE, RECORDER_LIBRARY, TOPICS, channel_encoding

log = logging.getLogger(__name__)

CHUNK_AGE_BENCH_S = 2.0       # bench s an open chunk may hold: what a kill -9 loses at most ...
MIN_CHUNK_AGE_WALL_S = 0.05    # ... but no more than about 20 fsync'd chunks per wall s
COMPRESSION = CompressionType.ZSTD  # ~0.2 ms per 256 KiB chunk here; the recovery writes it too
LIBRARY = RECORDER_LIBRARY
DERIVED_TOPICS = ("/gyro/samples", "/gyro/rate")  # written only through `gyro_samples`
_MEDIA_TYPES = {".yaml": "application/yaml", ".yml": "application/yaml",
                ".json": "application/json", ".txt": "text/plain"}
_MESSAGE_OVERHEAD = 31  # bytes a Message record adds around its data inside a chunk
_COUNTER_MODULO = sample_block.COUNTER_MODULO  # gyro frame counter is 16 bit


class RecordingFailed(RuntimeError):
    """The recording could not be written; the file keeps every chunk fsync'd before the failure (no
    footer: `bench recover` or `bench run --resume` makes it a valid file once there is room)."""


def _ns(t_s: float) -> int:
    return round(t_s * 1e9)


def _json(payload: dict) -> bytes:
    return json.dumps(payload, separators=(",", ":")).encode()


class _SampleBlocks:
    """Packs consecutive gyro samples into fixed-size blocks, restarting a block at every gap."""

    def __init__(self, block_samples: int):
        self._pulses = np.empty(block_samples, dtype=sample_block.PULSES)
        self._count = 0
        self._head: dict = {}           # t, uptime_s, dt_s, counter, lost of the open block
        self._next_counter = -1         # counter the next consecutive sample must carry
        self._dt_s = 0.0                # sample interval of the last samples, s

    def __len__(self) -> int:
        return self._count

    def continues(self, dt_s: float, counter0: int, lost: int) -> bool:
        """Whether samples starting at `counter0` follow the last ones with no gap."""
        return lost == 0 and counter0 == self._next_counter and dt_s == self._dt_s

    def add(self, t_s: np.ndarray, uptime_s: np.ndarray, pulses: np.ndarray, dt_s: float,
            counter0: int, lost: int, contiguous: bool) -> list[tuple[float, bytes]]:
        """Append samples; returns (bench time, message) of the blocks completed (or cut by a gap)."""
        done = [self.drain()] if self._count and not contiguous else []
        start = 0
        while start < len(pulses):
            if self._count == 0:
                self._head = {"t": float(t_s[start]), "uptime_s": float(uptime_s[start]),
                              "dt_s": float(dt_s), "counter": (counter0 + start) % _COUNTER_MODULO,
                              "lost": int(lost) if start == 0 else 0}
            take = min(len(pulses) - start, len(self._pulses) - self._count)
            self._pulses[self._count:self._count + take] = pulses[start:start + take]
            self._count += take
            start += take
            if self._count == len(self._pulses):
                done.append(self.drain())
        self._next_counter = (counter0 + len(pulses)) % _COUNTER_MODULO
        self._dt_s = dt_s
        return done

    def drain(self) -> tuple[float, bytes]:
        """(bench time, message) of the open block (must hold samples); the block is emptied."""
        head = self._head
        data = sample_block.encode(head["t"], head["uptime_s"], head["dt_s"], head["counter"], head["lost"],
                                   self._pulses[:self._count])
        self._count = 0
        return head["t"], data


class _RateIntegrator:
    """Sums pulses over whole low-rate intervals into deg/h, stamped with the interval's last
    sample; an interval cut by a gap is dropped rather than shown as a spike of a few samples."""

    def __init__(self, interval_s: float, pulse_weight_arcsec: float):
        self._interval_s = interval_s
        self._weight_arcsec = pulse_weight_arcsec
        self._n = 0                     # samples per interval
        self._sum = 0                   # pulses so far in the open interval
        self._count = 0                 # samples so far in the open interval

    def add(self, t_s: np.ndarray, uptime_s: np.ndarray, pulses: np.ndarray, dt_s: float,
            restart: bool) -> list[dict]:
        if restart:
            self._n = max(1, round(self._interval_s / dt_s))
            self._sum = self._count = 0
        need = self._n - self._count
        if len(pulses) < need:
            self._sum += int(pulses.sum())
            self._count += len(pulses)
            return []
        whole = (len(pulses) - need) // self._n
        sums = np.empty(whole + 1, dtype=np.int64)
        sums[0] = self._sum + int(pulses[:need].sum())
        sums[1:] = pulses[need:need + whole * self._n].reshape(whole, self._n).sum(axis=1)
        ends = need - 1 + self._n * np.arange(whole + 1)
        tail = pulses[need + whole * self._n:]
        self._sum, self._count = int(tail.sum()), len(tail)
        interval_s = self._n * dt_s
        # 1 pulse = weight arcsec; arcsec/s equals deg/h, so deg/h = sum * weight / interval.
        rates = sums * (self._weight_arcsec / interval_s)
        return [{"t": float(t_s[e]), "uptime_s": float(uptime_s[e]), "rate_dph": float(r),
                 "interval_s": interval_s} for e, r in zip(ends, rates, strict=True)]


def chunk_age_s(speed: float) -> float:
    """Wall s a chunk may stay open on a bench clock running `speed` times wall time: two bench
    seconds, so a kill -9 of an accelerated twin loses about as little of the run as one of a real
    bench (2 wall s at 1000x would be over half an hour of bench time); never above 2 wall s, which
    the twin's kept saves outlast (bench/engine/twin_state.py)."""
    return min(CHUNK_AGE_BENCH_S, max(MIN_CHUNK_AGE_WALL_S, CHUNK_AGE_BENCH_S / speed))


class Recorder:
    """Thread-safe MCAP writer for one recording segment; use as a context manager."""

    def __init__(self, path: Path, *, metadata: dict[str, dict[str, str]], attachments: list[Path],
                 gyro_block_samples: int = 2000, chunk_size: int = 256 * 1024,
                 chunk_age_s: float = 2.0, rate_interval_s: float = 1.0,
                 start_s: float | None = None, tee=None):
        """`chunk_size` bytes and `chunk_age_s` wall seconds bound what a kill -9 can lose;
        `rate_interval_s` is the `/gyro/rate` averaging interval in bench s; `start_s` is the
        bench time of opening (s since epoch, default: now), stamped on the attachments; `tee`, if
        given, is called (topic, log time ns, JSON bytes) with every message but the sample blocks
        (the live stream, bench/engine/foxglove_live.py): it must not block and never fails the recording."""
        _check_metadata(metadata)
        self.path = Path(path)
        self._lock = threading.Lock()
        self._chunk_size = chunk_size
        self._chunk_age_s = chunk_age_s
        self._blocks = _SampleBlocks(gyro_block_samples)
        self._rate = _RateIntegrator(rate_interval_s, float(metadata[META_GYRO]["pulse_weight_arcsec"]))
        self._pending_bytes = 0
        self._pending_since = 0.0       # wall monotonic s when the open chunk got its first data
        self._failure: RecordingFailed | None = None
        self._closed = False
        self._kept_bytes = 0            # file size at the last fsync: a record boundary
        contents = {Path(a): Path(a).read_bytes() for a in attachments}  # fail before the file exists
        self._file = open(self.path, "wb")
        # data CRCs: with them a reader can tell the header and metadata (no CRC of their own) intact
        self._writer = Writer(self._file, chunk_size=sys.maxsize, compression=COMPRESSION, enable_data_crcs=True)
        self._channels: dict[str, int] = {}
        self._sequences: dict[str, int] = {}
        self._tee = tee
        self._stop = threading.Event()
        try:
            with self._writing():
                self._start(metadata, contents, _ns(time.time() if start_s is None else start_s))
        except RecordingFailed:
            self.path.unlink(missing_ok=True)   # not one chunk in it: no file is better than a file no reader takes
            raise
        self._ager = threading.Thread(target=self._close_aged_chunks, name="recorder-chunks", daemon=True)
        self._ager.start()

    def _start(self, metadata: dict[str, dict[str, str]], contents: dict[Path, bytes], opened_ns: int) -> None:
        self._writer.start(profile=PROFILE, library=LIBRARY)
        for name, record in metadata.items():
            self._writer.add_metadata(name, record)
        for attachment, data in contents.items():
            self._writer.add_attachment(create_time=attachment.stat().st_mtime_ns, log_time=opened_ns,
                                        name=attachment.name,
                                        media_type=_MEDIA_TYPES.get(attachment.suffix, "text/plain"),
                                        data=data)
        for topic in TOPICS:
            encoding = channel_encoding(topic)
            schema_id = self._writer.register_schema(encoding.schema_name, encoding.schema_encoding,
                                                     encoding.schema_data)
            self._channels[topic] = self._writer.register_channel(topic, encoding.message_encoding, schema_id)
            self._sequences[topic] = 0
        self._sync()

    @property
    def failed(self) -> bool:
        return self._failure is not None

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def gyro_samples(self, t_s: np.ndarray, uptime_s: np.ndarray, pulses: np.ndarray, dt_s: float,
                     counter0: int, lost: int) -> None:
        """Record consecutive samples (bench s, gyro s, pulse counts per `dt_s` s); `counter0` is the
        first sample's frame counter, `lost` the frames missing just before it."""
        pulses = np.asarray(pulses)
        low, high = sample_block.PULSE_RANGE
        if len(pulses) and (pulses.min() < low or pulses.max() > high):
            raise ValueError(f"gyro samples of {pulses.min()} ... {pulses.max()} pulses: the recording's counts "
                             f"are int32, {low} ... {high}")
        with self._writing():
            contiguous = self._blocks.continues(dt_s, counter0, lost)
            blocks = self._blocks.add(t_s, uptime_s, pulses, dt_s, counter0, lost, contiguous)
            rates = self._rate.add(t_s, uptime_s, pulses, dt_s, restart=not contiguous)
            for t, data in blocks:
                self._write("/gyro/samples", t, data)
            for rate in rates:
                self._write("/gyro/rate", rate["t"], _json(rate))

    def message(self, topic: str, t_s: float, payload: dict) -> None:
        """Record one message of a schema topic at bench time `t_s` (s); `t` is filled in."""
        if topic not in TOPICS or topic in DERIVED_TOPICS:
            raise ValueError(f"{topic!r} is not a topic the recorder takes messages for "
                             f"(known: {sorted(set(TOPICS) - set(DERIVED_TOPICS))})")
        missing = set(TOPICS[topic]["required"]) - {"t"} - set(payload)
        if missing:
            raise ValueError(f"{topic} message lacks field(s) {sorted(missing)}")
        with self._writing():
            self._write(topic, t_s, _json({**payload, "t": t_s}))

    def event(self, t_s: float, kind: str, *, step: int = -1, label: str = "", segment: str = "",
              detail: str = "") -> None:
        """Record a bench event (kinds in `compensation.schema.EVENT_KINDS`)."""
        if kind not in EVENT_KINDS:
            raise ValueError(f"unknown event kind {kind!r} (known: {', '.join(EVENT_KINDS)})")
        with self._writing():
            self._write("/bench/events", t_s, _json({"t": t_s, "kind": kind, "step": step, "label": label,
                                                     "segment": segment, "detail": detail}))

    def flush(self) -> None:
        """Write the open gyro block and chunk to disk (fsync'd)."""
        with self._writing():
            self._flush_locked()

    def close(self) -> None:
        """Flush, then write the summary and footer so the file is complete. Idempotent; raises
        RecordingFailed (once) if the recording failed, now or before, in any thread."""
        if self._closed:
            return
        self._stop.set()
        self._ager.join()
        with self._lock:
            if self._closed:
                return
            if self._failure is None:
                try:
                    self._write_open_block()
                    self._writer.finish()
                    self._sync()
                    self._file.close()
                except OSError as exc:
                    self._fail(exc)
            self._closed = True
        if self._failure is not None:
            raise self._failure

    @contextmanager
    def _writing(self):
        """Hold the lock while writing; an OSError fails the whole recording (see `_fail`)."""
        with self._lock:
            self._check_open()
            try:
                yield
            except OSError as exc:
                raise self._fail(exc) from exc

    def _fail(self, error: OSError) -> RecordingFailed:
        """Close the file without its unwritten buffers and cut it back to the last fsync'd chunk: a torn
        chunk at its end would make even the streaming reader stop with an error before it."""
        try:
            self._file.close()   # flushes what it can: cut off below
        except OSError:
            pass
        kept = f"kept up to its last complete chunk ({self._kept_bytes:,} bytes)"
        try:
            os.truncate(self.path, self._kept_bytes)
        except OSError as cut:
            kept = f"could not cut it back to its last complete chunk ({cut.strerror})"
        reason = error.strerror or str(error)
        self._failure = RecordingFailed(f"recording {self.path}: {reason}; {kept}")
        return self._failure

    def _write(self, topic: str, t_s: float, data: bytes) -> None:
        log_ns = _ns(t_s)
        self._writer.add_message(self._channels[topic], log_time=log_ns, data=data,
                                 publish_time=log_ns, sequence=self._sequences[topic])
        self._sequences[topic] += 1
        if self._tee is not None and topic != "/gyro/samples":
            try:
                self._tee(topic, log_ns, data)
            except Exception:   # a viewer's stream is never worth the recording
                log.debug("live stream: %s not sent", topic, exc_info=True)
        if not self._pending_bytes:
            self._pending_since = time.monotonic()
        self._pending_bytes += len(data) + _MESSAGE_OVERHEAD
        if self._pending_bytes >= self._chunk_size:
            self._close_chunk()

    def _write_open_block(self) -> None:
        if len(self._blocks):
            self._write("/gyro/samples", *self._blocks.drain())

    def _flush_locked(self) -> None:
        self._write_open_block()
        self._close_chunk()

    def _close_chunk(self) -> None:
        self._writer.flush()
        self._sync()
        self._pending_bytes = 0

    def _sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())
        self._kept_bytes = self._file.tell()

    def _close_aged_chunks(self) -> None:
        """Background: no chunk (nor open gyro block) stays in memory longer than ~chunk_age_s."""
        while not self._stop.wait(self._chunk_age_s / 2):
            with self._lock:
                if self._closed or self._failure is not None:
                    return
                aged = time.monotonic() - self._pending_since >= self._chunk_age_s
                if (self._pending_bytes or len(self._blocks)) and aged:
                    try:
                        self._flush_locked()
                    except OSError as failure:  # disk full or gone: the next call (or close) raises it
                        self._fail(failure)
                        return
                if not self._pending_bytes and len(self._blocks) == 0:
                    self._pending_since = time.monotonic()

    def _check_open(self) -> None:
        if self._failure is not None:
            raise self._failure
        if self._closed:
            raise RuntimeError(f"recording {self.path} is closed")


def _check_metadata(metadata: dict[str, dict[str, str]]) -> None:
    for name, record in metadata.items():
        for key, value in record.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise TypeError(f"metadata {name}.{key} must be str -> str, got {value!r}")
    try:
        float(metadata[META_GYRO]["pulse_weight_arcsec"])
    except (KeyError, ValueError) as missing:
        raise ValueError(f"metadata '{META_GYRO}' needs a numeric pulse_weight_arcsec "
                         "for the /gyro/rate channel") from missing
