"""The offline twin's runs (drivers/sim/offline.py) as the report sees run folders, without MCAP.

The report judges `reports.runs.Run`s; here each is built from a twin frame as the loader would
leave it (segments named as the procedures name them, the bench and gyro metadata, the chamber
profile, a completed journal with its plan), so the report's logic meets the twin's physics:
turn-on scatter, its own noise, a table misaligned in the world while the angles stay nominal.
"""

import hashlib
from pathlib import Path

import numpy as np
import pandas as pd

from compensation.load import ChamberProfile
from compensation.measurands import SetupUncertainty
from compensation.schema import META_BENCH, META_GYRO, META_PROCEDURE, META_UNIT
from compensation.streamed_inputs import FrameBlocks
from drivers.sim import offline
from reports.content import Calibration
from reports.runs import PlannedStep, Progress, Run, TracedFile

LATITUDE_DEG, TILT_DEG = 50.45, 55.0    # deg, as config/bench.yaml
SERIAL = "RL16-0042"
# the twin's phase labels -> the segments procedures/thermal_sweep.yaml and orientation_4x4.yaml tag
SEGMENT_NAMES = {"warm-up 20 degC": "warmup_+20", "ramp to -40 degC": "ramp_down_-40",
                 "soak -40 degC": "plateau_-40", "ramp to +50 degC": "ramp_up_+50", "soak +50 degC": "plateau_+50",
                 "ramp to 20 degC": "return_+20", "soak 20 degC": "plateau_+20", "warm-up N": "warmup"}


def twin_frame(plan: list[offline.Phase], seed: int, **options) -> pd.DataFrame:
    """A twin run at 1 Hz with the procedures' segment names in `label`."""
    frame = offline.simulate_run(plan, seed=seed, sample_rate_hz=1.0, latitude_deg=LATITUDE_DEG,
                                 tilt_deg=TILT_DEG, **options)
    frame["label"] = frame["label"].map(lambda name: SEGMENT_NAMES.get(name, name))
    return frame


def twin_run(frame: pd.DataFrame, name: str, procedure: str, acceptance: str) -> Run:
    """A completed run folder's view of `frame` (twin_frame), its recording named by a hash of its data."""
    plan = frame.groupby("segment", sort=True)["label"].first()
    digest = hashlib.sha256(np.ascontiguousarray(frame["rate_dph"].to_numpy()).tobytes()).hexdigest()
    recording = Path(name) / "recording.mcap"
    data = frame.drop(columns=["air_c", "label"])
    data.attrs.update(
        name=name, sources=[{"path": str(recording), "sha256": digest}],
        segment_labels={int(k): str(v) for k, v in plan.items()},
        metadata={META_UNIT: {"serial_cli": SERIAL, "serial_reported": SERIAL, "unit_type": "RL-16"},
                  META_PROCEDURE: {"name": procedure, "version": "1.0", "acceptance": acceptance},
                  META_BENCH: {"station": "twin", "site_latitude_deg": str(LATITUDE_DEG),
                               "fixture_tilt_deg": str(TILT_DEG), "simulated": "True"},
                  META_GYRO: {"pulse_weight_arcsec": "1.0", "sample_rate_hz": "1.0"}},
        chamber=ChamberProfile(frame["time_s"].to_numpy(), frame["air_c"].to_numpy()))
    seconds = frame.groupby("segment")["time_s"].count()
    steps = tuple(PlannedStep(index=int(k), kind="record", segment=str(plan[k]), dwell_s=float(seconds[k]))
                  for k in plan.index)
    progress = Progress(journal=True, steps=len(steps), plan=steps, done=frozenset(s.index for s in steps),
                        status="completed", message="")
    return Run(folder=Path(name), acceptance=(acceptance,), files=(TracedFile("recording", recording, digest),),
               blocks=FrameBlocks(data), started_s=0.0, ended_s=float(frame["time_s"].iloc[-1]), notes=(),
               duration_scale=1.0, progress=progress, setup=SetupUncertainty(), setup_recorded=())


def calibration_of(fit, runs: list[Run]) -> Calibration:
    """A calibration fitted on `runs` (their recordings its inputs with role fit), as the report reads it."""
    inputs = [{"path": str(f.path), "sha256": f.sha256, "role": "fit"} for r in runs for f in r.files]
    return Calibration(path=Path("calibration.json"), sha256="c" * 64, fit=fit,
                       record={"inputs": inputs, "covariance": {"method": "block sandwich"}})
