"""The gyro's timeline as its frames tell it: switch-on sessions, sample times, lost frames.

Sample times come from the gyro's own sample numbers (uptime = n / sample rate) plus one estimated
switch-on bench time per session, so jitter in frame arrival never reaches the data. Counter gaps
and checksum failures are counted here too, since they are found while numbering the samples.
"""

from collections.abc import Callable
from dataclasses import dataclass, field
from types import ModuleType

import numpy as np


@dataclass(frozen=True)
class GyroBlock:
    """Samples drained in one call, oldest first; `lost` samples are missing among/before them."""

    t_s: np.ndarray        # bench time of each sample's end, s (switch-on estimate + uptime)
    uptime_s: np.ndarray   # operating time since switch-on at each sample's end, s
    pulses: np.ndarray     # int64 pulse counts over each sample interval
    counter: int           # 16-bit frame counter of the first sample (0 if empty)
    lost: int              # samples missing since the previous block (gaps, corrupt frames too)


@dataclass(frozen=True)
class GyroTemperatures:
    t_s: float        # bench time of the measurement, s
    uptime_s: float   # operating time at the measurement, s (0 while off)
    t1_c: float       # degC
    t2_c: float       # degC
    housing_c: float  # degC


@dataclass
class _Session:
    """One switched-on period: sample numbers count from its switch-on."""

    switch_on_s: float                  # estimated bench time of switch-on, s
    last_n: int                         # newest sample number known (reference for unwrapping)
    last_good_n: int | None             # newest sample number received intact
    delivered: bool = False             # samples handed out: the estimate is now held
    numbers: list[int] = field(default_factory=list)   # received, not yet drained
    pulses: list[int] = field(default_factory=list)


class GyroTimeline:
    """Everything the frames say, updated frame by frame (callers hold the driver's lock)."""

    def __init__(self, bench_now: Callable[[], float], layout: ModuleType):
        """`layout`: the gyro frame layout (a module like drivers.gyro_frames) the frames follow."""
        self._bench_now = bench_now
        self._frames = layout
        self.frames = self.lost = self.corrupt = self.status = 0
        self.identity = None   # the layout's IdentityFrame, once one arrived
        self.identity_seen = 0        # identity frames so far
        self.status_seen = 0          # uptime (status) frames so far
        self.temperatures: GyroTemperatures | None = None
        self._session: _Session | None = None
        self._drained_sessions: list[_Session] = []
        self._unplaced: list[tuple[int, int]] = []   # (counter, pulses) before any reference
        self._corrupt_rates = 0       # corrupt rate frames since the last intact one
        self._block_lost = 0

    def on_rejected(self, function: int) -> None:
        """A frame the transport's own check rejected: corrupt; a rate frame's sample is missing."""
        self.corrupt += 1
        if function == self._frames.RATE_FUNCTION:
            self._corrupt_rates += 1

    def on_rate(self, payload: bytes) -> None:
        try:
            frame = self._frames.decode_rate(payload)
        except self._frames.FrameError:
            self.corrupt += 1
            self._corrupt_rates += 1
            return
        self.status = frame.status
        if self._session is None:
            self._unplaced.append((frame.counter, frame.pulses))
        else:
            self._place(self._session, frame.counter, frame.pulses)

    def _place(self, session: _Session, counter: int, pulses: int) -> None:
        n = self._sample_number(session, counter)
        if session.last_good_n is not None:
            gap = n - session.last_good_n - 1
            if gap < 0:
                return                # a repeat or out-of-order frame: already have it
            self._block_lost += gap
            self.lost += max(0, gap - self._corrupt_rates)
        self._corrupt_rates = 0
        session.last_good_n = n
        session.last_n = max(session.last_n, n)
        session.numbers.append(n)
        session.pulses.append(pulses)

    def _sample_number(self, session: _Session, counter: int) -> int:
        """The full sample number of a rate frame's 16-bit counter. Rate frames come in order, so a
        frame continues from the last one received (a gap of 0 ... modulus - 1), unless that would
        put it over half a turn past the newest uptime frame's number (then it is a repeat or came
        out of order); a gap the uptime frame proves longer than a turn adds whole turns.
        Unwrapping nearest to the uptime frame's number instead put a burst more than half a turn
        behind it (a reader 3 wall s behind a 1000x twin at 10 Hz) a whole turn into the future:
        65,536 samples "lost" and the data 6553.6 s late."""
        if session.last_good_n is None:
            return self._frames.unwrap_counter(counter, session.last_n)
        modulus = self._frames.COUNTER_MODULUS
        n = session.last_good_n + 1 + (counter - session.last_good_n - 1) % modulus
        if n - session.last_n > modulus // 2:
            return n - modulus
        return n + max(0, (session.last_n - n) // modulus) * modulus

    def on_uptime(self, payload: bytes) -> None:
        try:
            frame = self._frames.decode_uptime(payload)
        except self._frames.FrameError:
            self.corrupt += 1
            return
        self.status = frame.status
        self.status_seen += 1
        if not frame.status & self._frames.STATUS_POWERED:
            self._end_session()
            self._unplaced.clear()
            return
        if self.identity is None:
            return                    # no sample rate yet: cannot place samples in time
        n = frame.sample_number
        candidate = self._bench_now() - n / self.identity.sample_rate_hz
        session = self._session
        if session is None or n < session.last_n:
            self._end_session()
            if n == 0:
                self._unplaced.clear()    # they belong to a switch-on we never saw
            # No gap is counted before a session's first sample: the laser locks (and samples
            # start) some seconds after switch-on, at a sample number the driver cannot know.
            session = self._session = _Session(candidate, n, None)
        else:
            # Each arrival is at least the link latency late, so the earliest (arrival - uptime)
            # is the best estimate; it is held once samples went out, so t_s never steps back.
            if not session.delivered:
                session.switch_on_s = min(session.switch_on_s, candidate)
            session.last_n = max(session.last_n, n)
        for counter, pulses in self._unplaced:
            self._place(session, counter, pulses)
        self._unplaced.clear()

    def _end_session(self) -> None:
        if self._session is not None and self._session.numbers:
            self._drained_sessions.append(self._session)
        self._session = None

    def on_temperature(self, payload: bytes) -> None:
        try:
            frame = self._frames.decode_temperature(payload)
        except self._frames.FrameError:
            self.corrupt += 1
            return
        session, identity = self._session, self.identity
        if session is not None and identity is not None:
            uptime_s = self._frames.unwrap_counter(frame.sample_ref, session.last_n, 256) / identity.sample_rate_hz
            t_s = session.switch_on_s + uptime_s
        else:
            uptime_s, t_s = 0.0, self._bench_now()
        self.temperatures = GyroTemperatures(t_s, uptime_s, frame.t1_c, frame.t2_c, frame.housing_c)

    def on_identity(self, payload: bytes) -> None:
        try:
            self.identity = self._frames.decode_identity(payload)
        except self._frames.FrameError:
            self.corrupt += 1
            return
        self.identity_seen += 1

    def take_block(self) -> GyroBlock:
        sessions = [s for s in self._drained_sessions + [self._session] if s and s.numbers]
        self._drained_sessions = []
        if not sessions:
            empty = np.empty(0)
            return GyroBlock(empty, empty, np.empty(0, dtype=np.int64), 0, 0)
        rate_hz = self.identity.sample_rate_hz    # sessions only start once it is known
        uptime_s = [np.asarray(s.numbers, dtype=np.float64) / rate_hz for s in sessions]
        block = GyroBlock(
            t_s=np.concatenate([s.switch_on_s + u for s, u in zip(sessions, uptime_s, strict=True)]),
            uptime_s=np.concatenate(uptime_s),
            pulses=np.concatenate([np.asarray(s.pulses, dtype=np.int64) for s in sessions]),
            counter=sessions[0].numbers[0] % self._frames.COUNTER_MODULUS,
            lost=self._block_lost)
        for session in sessions:
            session.numbers, session.pulses = [], []
            session.delivered = True
        self._block_lost = 0
        return block
