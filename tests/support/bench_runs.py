"""A Runner on a simulated bench the test opened, and the fault and journal helpers that drive it;
shared by tests/test_runner.py and tests/test_faults.py."""

import threading
import time
from pathlib import Path

from bench.engine import run_folder
from bench.engine.runner import Runner
from bench.engine.session import BenchSession
from bench.engine.start import prepare
from tests.conftest import UNIT, journal, read_recording, run_dirs, write_bench_config

RECORD_STEP = 2   # index of the first record step of tests.conftest.long_record()


class BenchRun:
    """A Runner on a session the test opened, so the test can reach the simulated bench's faults.
    `config`: a bench config file (write_bench_config's, by default)."""

    def __init__(self, folder: Path, procedure_text: str, config: Path | None = None, **runner_kwargs):
        (folder / "procedure.yaml").write_text(procedure_text)
        self.loaded, self.procedure = prepare(config or write_bench_config(folder), folder / "procedure.yaml")
        self.run_dir = run_folder.create(folder / "runs", UNIT, self.procedure.header.name,
                                         self.procedure.path, self.loaded.path)
        self.session = BenchSession(self.loaded).open()
        self.runner = Runner(self.session, self.procedure, self.run_dir, UNIT, **runner_kwargs)

    def during_step(self, index: int, action, after_wall_s: float = 0.05) -> threading.Thread:
        """Call `action(faults)` once the run is `after_wall_s` into step `index`."""
        def watch():
            while self.runner.context is None or self.runner.context.step_index < index:
                time.sleep(0.002)
            time.sleep(after_wall_s)
            action(self.session.sim.faults)
        thread = threading.Thread(target=watch, daemon=True)
        thread.start()
        return thread

    def wait_for_hold(self, label: str, timeout_wall_s: float = 10.0) -> None:
        """Return once the run holds on `label` (or after `timeout_wall_s`): a fault kept until the
        bench has noticed it does not race the run's timing on a loaded machine."""
        deadline = time.monotonic() + timeout_wall_s
        while label not in self.runner.context.holding and time.monotonic() < deadline:
            time.sleep(0.005)

    def fault_until_held(self, name: str, on, off, label: str, min_wall_s: float = 0.0):
        """An action that sets a fault and clears it once the run holds on `label`, and not before
        `min_wall_s` wall seconds."""
        def action(faults):
            setattr(faults, name, on)
            time.sleep(min_wall_s)
            self.wait_for_hold(label)
            setattr(faults, name, off)
        return action

    def recording(self) -> dict:
        return read_recording(self.run_dir / "recording.mcap")

    def close(self) -> None:
        self.session.close()


def fault_for(name: str, on, off, wall_s: float):
    """An action that sets a fault, keeps it `wall_s` wall seconds, then clears it."""
    def action(faults):
        setattr(faults, name, on)
        time.sleep(wall_s)
        setattr(faults, name, off)
    return action


def wait_for_step_done(runs: Path, count: int, child, timeout_s: float = 30.0, poll_s: float = 0.01) -> Path:
    """The run folder once its journal has `count` step_done records (the child still running);
    `poll_s` wall s between looks (a kill meant to land inside a step of a few ms needs 1 ms)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert child.poll() is None, child.stdout.read()
        for run_dir in run_dirs(runs):
            if sum(r["event"] == "step_done" for r in journal(run_dir)) >= count:
                return run_dir
        time.sleep(poll_s)
    raise AssertionError(f"no run reached {count} completed steps in {timeout_s} s")
