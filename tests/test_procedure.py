"""Procedure files as a technician meets them: the shipped ones validate, broken ones are refused
with `file:line: field: ...` before any instrument is touched, and the JSON Schema fits the format."""

import json
import os
import re
import socket
from pathlib import Path

import pytest
import yaml

from bench.cli import main as bench
from bench.procedure.compile import load_procedure
from bench.yamlfile import InputError
from tests.conftest import REPO, SHORT_SWEEP, UNIT

SHIPPED = sorted((REPO / "procedures").glob("*.yaml"))
MALFORMED = REPO / "tests/data/procedures"
DEFAULT_CONFIG = REPO / "config/bench.yaml"

# file -> (line, field, what the message says)
BROKEN = {
    "unknown_step_kind.yaml": (5, "steps.1.set_temprature", "unknown step kind"),
    "bad_type.yaml": (5, "steps.0.set_temperature.setpoint_c", "valid number"),
    "unknown_field.yaml": (7, "steps.1.soak.hold_mins", "unknown field"),
    "setpoint_out_of_limits.yaml": (5, "step 2 set_temperature.setpoint_c",
                                    "-70.0 degC is outside the bench limits -55.0 ... 85.0"),
    "unknown_orientation.yaml": (5, "step 2 move.orientation", "'NE' is not in the bench config"),
    "yaml_syntax_error.yaml": (6, "YAML syntax error", "while parsing a flow mapping that starts on line 5"),
    "loop_without_values.yaml": (5, "steps.0.loop.over.position", "non-empty list"),
    "rate_above_limit.yaml": (6, "step 2 rate.dps", "rate 400.0 deg/s beyond the bench limit +-300.0 deg/s"),
}


def test_broken_examples_are_all_listed():
    assert {p.name for p in MALFORMED.glob("*.yaml")} == set(BROKEN)


# --- shipped procedures ------------------------------------------------------------------------

def test_the_procedures_of_the_design_are_shipped_the_nightly_as_calibration_and_verification():
    assert {p.stem for p in SHIPPED} == {"thermal_sweep", "orientation_4x4", "static_warmup",
                                         "nightly_calibration", "short_sweep", "design_revision", "sensor_placement",
                                         "thermal_profile_slow", "thermal_profile_medium", "thermal_profile_fast",
                                         "turn_on_repeatability", "scale_factor"}


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_procedure_passes_bench_validate_on_the_default_config(path, capsys):
    assert bench(["validate", str(path), "--config", str(DEFAULT_CONFIG)]) == 0
    out = capsys.readouterr().out
    assert "limits OK" in out
    steps = load_procedure(path).steps
    assert len(re.findall(r"^\s+\d+\s+\+", out, flags=re.M)) == len(steps)   # one line per step


def test_validate_estimates_the_thermal_sweep_at_over_ten_bench_hours(capsys):
    bench(["validate", str(REPO / "procedures/thermal_sweep.yaml"), "--config", str(DEFAULT_CONFIG)])
    hours = int(re.search(r"estimated duration (\d+) h", capsys.readouterr().out).group(1))
    assert 10 <= hours <= 20


def test_validate_json_prints_the_compiled_step_list(capsys):
    assert bench(["validate", "--json", str(REPO / "procedures/orientation_4x4.yaml"),
                  "--config", str(DEFAULT_CONFIG)]) == 0
    steps = json.loads(capsys.readouterr().out)["steps"]
    assert [s["index"] for s in steps] == list(range(len(steps)))


def test_a_loop_unrolls_with_its_value_substituted_in_every_field():
    steps = load_procedure(REPO / "procedures/orientation_4x4.yaml").steps
    moves = [s for s in steps if s.kind == "move"]
    assert [s.params["orientation"] for s in moves] == ["N", "N", "E", "S", "W", "R0", "R90", "R180", "R270"]
    assert moves[2].label == "table to E" and moves[2].loop == {"position": "E"}


def test_step_lines_point_into_the_file(tmp_path):
    path = tmp_path / "short.yaml"
    path.write_text(SHORT_SWEEP)
    lines = path.read_text().splitlines()
    for step in load_procedure(path).steps:
        assert lines[step.line - 1].strip().startswith(f"- {step.kind}:")


def test_the_procedure_hash_is_the_files_sha256(tmp_path):
    import hashlib
    path = tmp_path / "short.yaml"
    path.write_text(SHORT_SWEEP)
    assert load_procedure(path).sha256 == hashlib.sha256(SHORT_SWEEP.encode()).hexdigest()


# --- broken procedures -------------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(BROKEN))
def test_bench_validate_names_file_line_and_field_and_exits_2(name, capsys):
    line, field, says = BROKEN[name]
    path = MALFORMED / name
    assert bench(["validate", str(path), "--config", str(DEFAULT_CONFIG)]) == 2
    out = capsys.readouterr().err.strip()
    assert out.startswith(f"{path}:{line}: {field}"), out
    assert says in out


def test_nothing_in_a_procedure_file_is_executed(tmp_path):
    marker = tmp_path / "executed"
    path = tmp_path / "evil.yaml"
    path.write_text(f'procedure: !!python/object/apply:os.system ["touch {marker}"]\nsteps: []\n')
    with pytest.raises(InputError, match=rf"^{re.escape(str(path))}:1: YAML syntax error"):
        load_procedure(path)
    assert not marker.exists()


def test_a_move_needs_either_an_orientation_or_angles(tmp_path):
    path = tmp_path / "both.yaml"
    path.write_text('procedure: {name: both, version: "1"}\nsteps:\n  - move: {orientation: N, outer_deg: 90}\n')
    with pytest.raises(InputError, match=r":3: steps.0.move: give either orientation or outer_deg"):
        load_procedure(path)


@pytest.fixture
def instrument_ports():
    """Three loopback listeners where a real bench's chamber, table and gyro interface would answer."""
    listeners = []
    for _ in range(3):
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        s.listen()
        s.setblocking(False)
        listeners.append(s)
    yield listeners
    for s in listeners:
        s.close()


def connections(listener: socket.socket) -> int:
    count = 0
    while True:
        try:
            listener.accept()[0].close()
            count += 1
        except BlockingIOError:
            return count


@pytest.fixture
def real_bench_config(tmp_path, instrument_ports) -> Path:
    """A bench config without the simulator: its instruments are the three listeners."""
    chamber, table, gyro = (s.getsockname()[1] for s in instrument_ports)
    path = tmp_path / "real_bench.yaml"
    path.write_text(yaml.safe_dump({
        "station": f"test-{os.getpid()}-{tmp_path.name}", "runs_dir": str(tmp_path / "runs"),
        "chamber": {"host": "127.0.0.1", "port": chamber, "timeout_s": 0.2, "retries": 0,
                    "min_setpoint_c": -55, "max_setpoint_c": 85},
        "table": {"url": f"socket://127.0.0.1:{table}", "timeout_s": 0.2},
        "gyro": {"interface": "serial", "channel": f"socket://127.0.0.1:{gyro}", "timeout_s": 0.2},
    }))
    return path


@pytest.mark.parametrize("name", sorted(BROKEN))
def test_bench_run_of_a_broken_procedure_exits_2_and_touches_no_instrument(
        name, real_bench_config, instrument_ports, tmp_path, capsys):
    code = bench(["run", str(MALFORMED / name), "--unit", UNIT, "--config", str(real_bench_config)])
    assert code == 2
    assert f"{MALFORMED / name}:{BROKEN[name][0]}: " in capsys.readouterr().err
    assert [connections(s) for s in instrument_ports] == [0, 0, 0]
    assert not (tmp_path / "runs").exists()


def test_bench_run_of_a_good_procedure_does_reach_the_instruments(real_bench_config, instrument_ports, tmp_path):
    """The control for the test above: the listeners do see a run that gets past the checks."""
    path = tmp_path / "short.yaml"
    path.write_text(SHORT_SWEEP)
    code = bench(["run", str(path), "--unit", UNIT, "--config", str(real_bench_config)])
    assert code == 5                                  # the chamber listener never answers Modbus
    assert connections(instrument_ports[0]) >= 1


# --- JSON Schema -------------------------------------------------------------------------------

def conforms(value, schema: dict, root: dict) -> bool:
    """The subset of JSON Schema (2020-12) the exported schema uses; enough to check it structurally."""
    if "$ref" in schema:
        assert schema["$ref"].startswith("#/"), schema["$ref"]
        target = root
        for part in schema["$ref"][2:].split("/"):
            target = target[part]
        return conforms(value, target, root)
    if "oneOf" in schema:
        return sum(conforms(value, s, root) for s in schema["oneOf"]) == 1
    if "anyOf" in schema:
        return any(conforms(value, s, root) for s in schema["anyOf"])
    types = {"object": dict, "array": list, "string": str, "boolean": bool, "null": type(None),
             "integer": int, "number": (int, float)}
    kind = schema.get("type")
    if kind and (not isinstance(value, types[kind]) or (kind in ("number", "integer") and isinstance(value, bool))):
        return False
    if "enum" in schema and value not in schema["enum"]:
        return False
    if "const" in schema and value != schema["const"]:
        return False
    if isinstance(value, str) and "pattern" in schema and not re.search(schema["pattern"], value):
        return False
    if isinstance(value, (int, float)):
        if "exclusiveMinimum" in schema and not value > schema["exclusiveMinimum"]:
            return False
        if "minimum" in schema and not value >= schema["minimum"]:
            return False
    if isinstance(value, list):
        if len(value) < schema.get("minItems", 0):
            return False
        return all(conforms(v, schema["items"], root) for v in value) if "items" in schema else True
    if isinstance(value, dict):
        props = schema.get("properties", {})
        if not set(schema.get("required", [])) <= set(value):
            return False
        if not schema.get("minProperties", 0) <= len(value) <= schema.get("maxProperties", len(value)):
            return False
        extra = schema.get("additionalProperties", True)
        for key, v in value.items():
            if key in props:
                if not conforms(v, props[key], root):
                    return False
            elif extra is False or (isinstance(extra, dict) and not conforms(v, extra, root)):
                return False
    return True


@pytest.fixture(scope="module")
def exported_schema() -> dict:
    import contextlib
    import io
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert bench(["validate", "--schema"]) == 0
    return json.loads(out.getvalue())


def test_schema_is_a_draft_2020_12_json_schema(exported_schema):
    assert exported_schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert exported_schema["required"] == ["procedure", "steps"]


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_schema_accepts_every_shipped_procedure(path, exported_schema):
    assert conforms(yaml.safe_load(path.read_text()), exported_schema, exported_schema)


@pytest.mark.parametrize("name", ["unknown_step_kind.yaml", "bad_type.yaml", "unknown_field.yaml",
                                  "loop_without_values.yaml"])
def test_schema_rejects_what_the_compiler_rejects(name, exported_schema):
    assert not conforms(yaml.safe_load((MALFORMED / name).read_text()), exported_schema, exported_schema)


def test_a_soak_whose_hold_exceeds_its_timeout_is_refused_at_its_line(tmp_path):
    path = tmp_path / "soak.yaml"
    path.write_text('procedure: {name: x, version: "1"}\nsteps:\n  - set_temperature: {setpoint_c: 20}\n'
                    '  - soak: {hold_min: 200, timeout_min: 180}\n')
    with pytest.raises(InputError, match=r"soak.yaml:4: steps\.1\.soak: hold_min 200 must be shorter"):
        load_procedure(path)
