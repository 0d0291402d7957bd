"""World-model parameters from YAML (config/world_sim.yaml): one section per physics part.

Each section maps onto its frozen params dataclass; an unknown key or a wrong type is an error
naming the file and the key, so a typo never silently leaves a default in force.
"""

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import yaml
from pydantic import TypeAdapter, ValidationError

from drivers.sim.chamber_physics import ChamberParams
from drivers.sim.gyro_physics import GyroParams
from drivers.sim.kinematics import TableAlignment
from drivers.sim.logger_spots import LoggerParams
from drivers.sim.table_motion import AxisParams


@dataclass(frozen=True)
class WorldParams:
    chamber: ChamberParams = ChamberParams()
    # a rate table's outer axis: spins to 500 deg/s (scale factor plateaus), swings between
    # positions at 20 deg/s unless a move asks otherwise
    table_outer: AxisParams = AxisParams(continuous=True, max_rate_dps=500.0, move_rate_dps=20.0)
    table_inner: AxisParams = AxisParams()
    gyro: GyroParams = GyroParams()
    table_alignment: TableAlignment = TableAlignment()
    logger: LoggerParams = LoggerParams()


_SECTIONS = {"chamber": ChamberParams, "table_outer": AxisParams, "table_inner": AxisParams, "gyro": GyroParams,
             "table_alignment": TableAlignment, "logger": LoggerParams}


def load_world_params(path: Path | str) -> WorldParams:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"{path}: cannot read world parameters: {exc}") from None
    unknown = set(data) - set(_SECTIONS)
    if unknown:
        raise ValueError(f"{path}: unknown section(s) {sorted(unknown)}; expected {sorted(_SECTIONS)}")
    defaults = WorldParams()
    parts = {}
    for name, cls in _SECTIONS.items():
        section = data.get(name) or {}
        known = {f.name for f in dataclasses.fields(cls)}
        if set(section) - known:
            raise ValueError(f"{path}: {name}: unknown key(s) {sorted(set(section) - known)}")
        try:
            merged = {**dataclasses.asdict(getattr(defaults, name)), **section}
            parts[name] = TypeAdapter(cls).validate_python(merged)
        except ValidationError as exc:
            raise ValueError(f"{path}: {name}: {exc.errors()[0]['loc']}: {exc.errors()[0]['msg']}") from None
    return WorldParams(**parts)
