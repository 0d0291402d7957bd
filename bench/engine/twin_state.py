"""The simulated world's state, kept in the run folder while a run goes on (simulated bench only).

A twin restarted after a kill continues the world as it was a moment before, commands of the step
the kill cut included (the gyro switched on, a new set point, a table half-way): real instruments
go on like that while the bench software is down. The world is saved every SAVE_WALL_S and at once
after a command; the file keeps the saves of the last KEEP_WALL_S, because a kill loses the
recording's last chunk (up to two bench seconds, at least 0.05 wall s): the resumed twin starts from the newest save the
recording still covers, so bench time neither goes back nor jumps over unrecorded time. Written
atomically: a kill mid-write leaves the previous file.
"""

import json
import logging
import os
import time
from pathlib import Path

from bench.yamlfile import InputError

log = logging.getLogger(__name__)

TWIN_STATE = "twin_state.json"
SAVE_WALL_S = 0.25   # wall s between saves while nothing is commanded
KEEP_WALL_S = 5.0    # wall s of saves kept: longer than the recorder's chunk age


class TwinKeeper:
    def __init__(self, session, run_dir: Path):
        self._session = session
        self._path = Path(run_dir) / TWIN_STATE
        self._saves: list[tuple[float, dict]] = []   # (wall s, World.snapshot())
        self._demands: tuple | None = None
        self._failed = False    # a save failed (said once)

    def save_if_due(self) -> None:
        """Save the world if a command changed it or SAVE_WALL_S passed (called after each drain)."""
        demands = self._session.twin_demands()
        now = time.monotonic()
        if demands is None or (demands == self._demands and self._saves
                               and now - self._saves[-1][0] < SAVE_WALL_S):
            return
        self._demands = demands
        self._saves = [(w, s) for w, s in self._saves if now - w <= KEEP_WALL_S]
        self._saves.append((now, self._session.twin_state()))
        partial = self._path.with_name(self._path.name + ".partial")
        try:
            with open(partial, "w", encoding="utf-8") as f:
                json.dump({"saves": [state for _, state in self._saves]}, f)
                f.flush()
                os.fsync(f.fileno())
            os.replace(partial, self._path)
        except OSError as exc:   # a full disk: the recording reports it; the twin's aid is not worth a run
            if not self._failed:
                log.warning("could not save the simulated world's state (%s); a resume restarts its world", exc)
            self._failed = True
            partial.unlink(missing_ok=True)


def read_twin_state(run_dir: Path, recorded_until_s: float | None) -> dict | None:
    """The newest saved world state at or before bench time `recorded_until_s` (the end of the
    recorded data; the oldest save when none is), None if the run has none (real instruments)."""
    path = Path(run_dir) / TWIN_STATE
    if not path.is_file():
        return None
    try:
        saves = json.loads(path.read_text(encoding="utf-8"))["saves"]
        times = [float(state["t"]) for state in saves]
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the simulated world's state: {exc}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}:{exc.lineno}: not JSON ({exc.msg}); expected the simulated world's "
                         "state as the bench wrote it") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path}: expected {{\"saves\": [world states with a time 't']}}, "
                         f"got {type(exc).__name__}: {exc}") from None
    if not saves:
        return None
    by_time = sorted(zip(times, range(len(saves)), strict=True))
    covered = [i for t, i in by_time if recorded_until_s is None or t <= recorded_until_s]
    return saves[covered[-1] if covered else by_time[0][1]]
