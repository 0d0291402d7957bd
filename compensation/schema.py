"""The recording contract: MCAP topics and their JSON schemas, defined once.

The recorder (bench/) imports this module to write; the loaders here read with it. Every
message is JSON so Foxglove opens and plots the file with no plug-in. Message `log_time` is
bench time in nanoseconds since the Unix epoch; every payload also carries `t` (bench time, s)
so plots need no conversion.

High-rate gyro data goes in blocks (one message per block of samples: the Python writer costs
about 10 us a message); `/gyro/rate` is the low-rate companion that plots directly. Since
contract 2 the blocks are binary, ROS 1 encoded (compensation/sample_block.py, ADR 0016): the
JSON schema of `/gyro/samples` below is contract 1's, which older recordings carry.
"""

import json
from dataclasses import dataclass

from compensation import sample_block

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"
PROFILE = ""
# The MCAP header's library names the recording contract a file was written under.
RECORDER_LIBRARY = "gyrobench recorder 2"   # every file the recorder writes now: binary sample blocks
LEGACY_RECORDER_LIBRARY = "gyrobench recorder"   # contract 1 (before ADR 0016): sample blocks as JSON

_NUM = {"type": "number"}
_INT = {"type": "integer"}
_STR = {"type": "string"}
_BOOL = {"type": "boolean"}


def _object(title: str, description: str, **props: dict) -> dict:
    return {"title": title, "description": description, "type": "object", "properties": props,
            "required": list(props)}


TOPICS: dict[str, dict] = {
    "/gyro/samples": _object(
        "gyrobench.GyroSampleBlock",
        "Consecutive gyro samples: pulse counts accumulated over each sample interval.",
        t=_NUM,                        # bench time of the first sample's end, s
        uptime_s=_NUM,                 # gyro operating time at the first sample's end, s
        dt_s=_NUM,                     # sample interval, s
        counter=_INT,                  # frame counter of the first sample (16-bit, wraps)
        pulses={"type": "array", "items": _INT},
        lost={"type": "integer", "description": "frames missing before this block (counter gaps)"},
    ),
    "/gyro/rate": _object(
        "gyrobench.GyroRate",
        "Raw angular rate averaged over one low-rate interval, deg/h, Earth rate included.",
        t=_NUM, uptime_s=_NUM, rate_dph=_NUM, interval_s=_NUM,
    ),
    "/gyro/temperature": _object(
        "gyrobench.GyroTemperature",
        "Monoblock sensors T1, T2 and the housing sensor, degC.",
        t=_NUM, uptime_s=_NUM, t1_c=_NUM, t2_c=_NUM, housing_c=_NUM,
    ),
    "/gyro/health": _object(
        "gyrobench.GyroHealth",
        "Link health counters since the start of the segment.",
        t=_NUM, frames=_INT, lost=_INT, corrupt=_INT, status=_INT,
    ),
    "/chamber/state": _object(
        "gyrobench.ChamberState",
        "Climatic chamber air temperature and demands, degC.",
        t=_NUM, air_c=_NUM, setpoint_c=_NUM, ramp_c_per_min=_NUM, running=_BOOL, alarm=_BOOL,
    ),
    "/table/state": _object(
        "gyrobench.TableState",
        "Two-axis motion simulator read-backs: outer (azimuth) and inner axis, deg and deg/s.",
        t=_NUM, outer_deg=_NUM, inner_deg=_NUM, outer_rate_dps=_NUM, inner_rate_dps=_NUM,
        interlock_closed=_BOOL, orientation=_STR,
    ),
    "/bench/events": _object(
        "gyrobench.BenchEvent",
        "Step start/end, segment start/end, orientation changes, holds, faults, operator answers.",
        t=_NUM, kind=_STR, step=_INT, label=_STR, segment=_STR, detail=_STR,
    ),
    "/logger/temperatures": _object(
        "gyrobench.LoggerTemperatures",
        "Temperature logger channels named in the bench config's logger section, degC; a channel "
        "whose sensor is broken (burnout) or out of range is null, its state saying which.",
        t=_NUM,
        temperature_c={"type": "object", "additionalProperties": {"type": ["number", "null"]}},
        state={"type": "object", "additionalProperties": {"enum": ["ok", "burnout", "fault"]}},
    ),
}
# Topics of an optional instrument: registered in every recording (the channel ids stay fixed), empty
# when the bench has no such instrument.
OPTIONAL_TOPICS = ("/logger/temperatures",)

# Event kinds written to /bench/events.
EVENT_KINDS = (
    "run_start", "run_end", "step_start", "step_end", "segment_start", "segment_end",
    "move_start", "orientation",   # a table move: from its command to in-position at the orientation
    "hold", "resume", "pause", "fault", "operator", "abort",
    "rate_steady",   # a rate step's table turns at its demand: the plateau's data starts (scale factor)
)

# Metadata record names.
META_UNIT = "unit"             # serial_cli, serial_reported, unit_type
META_PROCEDURE = "procedure"   # name, version, sha256, file
META_BENCH = "bench"           # station, config_sha256, site_latitude_deg, fixture_tilt_deg, speed
META_SOFTWARE = "software"     # name, version
META_INSTRUMENTS = "instruments"  # one key per instrument: its identity string
META_GYRO = "gyro"             # pulse_weight_arcsec, sample_rate_hz
META_LOGGER = "logger"         # one key per logger channel: JSON {input, location, sensor, position_mm}
META_RECOVERY = "recovery"     # by `bench recover`: source, kept_as, bytes_kept, bytes_total, lost (JSON spans)


# The recorder registers one schema and one channel per topic in TOPICS order, ids 1, 2, ... (a new
# topic is appended, never inserted), so a reader can still name the channels of a recording whose
# first chunk, the one that carries their definitions, is damaged.
CHANNEL_IDS = {topic: number for number, topic in enumerate(TOPICS, start=1)}

# Optional META_BENCH keys: the standard uncertainties the bench config states for the acceptance
# budgets (compensation.measurands.SetupUncertainty field -> key), deg and degC.
SETUP_UNCERTAINTY_KEYS = {"latitude_deg": "site_latitude_u_deg", "tilt_deg": "fixture_tilt_u_deg",
                          "azimuth_deg": "table_azimuth_u_deg", "temperature_c": "temperature_u_c"}


def schema_bytes(topic: str) -> bytes:
    """JSON schema of a topic (of `/gyro/samples`: contract 1's), as stored in the MCAP schema record."""
    return json.dumps(TOPICS[topic]).encode()


@dataclass(frozen=True)
class ChannelEncoding:
    """How a topic's schema and messages are encoded in one recording contract."""

    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str


def channel_encoding(topic: str, library: str = RECORDER_LIBRARY) -> ChannelEncoding:
    """The encoding of `topic` in a file whose header names `library` (a contract above)."""
    if topic == "/gyro/samples" and library != LEGACY_RECORDER_LIBRARY:
        return ChannelEncoding(sample_block.SCHEMA_NAME, sample_block.SCHEMA_ENCODING,
                               sample_block.DEFINITION.encode(), sample_block.MESSAGE_ENCODING)
    return ChannelEncoding(TOPICS[topic]["title"], SCHEMA_ENCODING, schema_bytes(topic), MESSAGE_ENCODING)
