"""Station folders as a lab meets them: `bench init` writes one and never overwrites an edit unless told,
commands find their config by --config, then $GYROBENCH_STATION, then ./config/, then the shipped default
(which writes nowhere), and every path in a config is relative to that file, whatever the working directory."""

import pytest

from bench import shipped
from bench.cli import main as bench
from bench.config import load_bench_config
from bench.nightly.config import load_nightly_config
from bench.station import ENV
from bench.yamlfile import InputError
from drivers.shipped import chamber_profile_dir
from reports.shipped import unit_types_file

STATION_FILES = ["config/bench.yaml", "config/bench_daq.yaml", "config/bench_logger.yaml", "config/bench_loopback.yaml",
                 "config/bench_revised.yaml", "config/foxglove_layout.json", "config/nightly.yaml",
                 "config/nightly_datasheet.yaml", "config/unit_types.yaml", "config/world_sim.yaml",
                 "config/world_sim_placement.yaml",
                 "config/world_sim_revised.yaml", "procedures/design_revision.yaml",
                 "procedures/nightly_calibration.yaml", "procedures/orientation_4x4.yaml",
                 "procedures/scale_factor.yaml", "procedures/sensor_placement.yaml", "procedures/short_sweep.yaml",
                 "procedures/static_warmup.yaml", "procedures/thermal_profile_fast.yaml",
                 "procedures/thermal_profile_medium.yaml", "procedures/thermal_profile_slow.yaml",
                 "procedures/thermal_sweep.yaml", "procedures/turn_on_repeatability.yaml"]


@pytest.fixture
def elsewhere(tmp_path, monkeypatch):
    """A working directory that is no station folder, and no station in the environment."""
    folder = tmp_path / "elsewhere"
    folder.mkdir()
    monkeypatch.chdir(folder)
    monkeypatch.delenv(ENV, raising=False)
    return folder


@pytest.fixture
def station(tmp_path, elsewhere, capsys):
    assert bench(["init", str(tmp_path / "lab")]) == 0
    capsys.readouterr()
    return tmp_path / "lab"


def test_init_writes_the_shipped_files_and_says_what_to_run_next(tmp_path, elsewhere, capsys):
    folder = tmp_path / "lab"
    assert bench(["init", str(folder)]) == 0
    out = capsys.readouterr().out
    written = sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())
    assert written == STATION_FILES
    assert all(f"wrote {folder / name}" in out for name in STATION_FILES)
    assert f"next: cd {folder} && bench check" in out
    assert (folder / "config/bench.yaml").read_bytes() == (shipped.config_dir() / "bench.yaml").read_bytes()
    assert (folder / "config/unit_types.yaml").read_bytes() == unit_types_file().read_bytes()
    assert not (folder / "config/chamber_profiles").exists()   # firmware facts stay with the package


def test_init_never_overwrites_an_edit_without_force(station, capsys):
    edited = station / "config/bench.yaml"
    edited.write_text("station: our-bench\n")
    (station / "procedures/short_sweep.yaml").unlink()
    assert bench(["init", str(station)]) == 2
    err = capsys.readouterr().err
    assert "nothing written (--force overwrites them)" in err and str(edited) in err
    assert edited.read_text() == "station: our-bench\n"
    assert not (station / "procedures/short_sweep.yaml").exists()   # nothing at all was written
    assert bench(["init", str(station), "--force"]) == 0
    assert edited.read_bytes() == (shipped.config_dir() / "bench.yaml").read_bytes()
    assert (station / "procedures/short_sweep.yaml").is_file()


def test_a_station_config_puts_runs_beside_it_whatever_the_working_directory(station):
    loaded = load_bench_config(station / "config/bench.yaml")
    assert loaded.runs_dir == (station / "runs").resolve()
    assert loaded.unit_types_path == (station / "config/unit_types.yaml").resolve()
    nightly = load_nightly_config(station / "config/nightly.yaml")
    assert nightly.results_dir == (station / "nightly").resolve()
    assert nightly.database == (station / "nightly/history.sqlite").resolve()
    assert nightly.resolve(nightly.config.calibration[0]) == (station / "procedures/nightly_calibration.yaml")


def test_lookup_order_is_option_then_environment_then_working_directory(station, tmp_path, monkeypatch):
    other = tmp_path / "other"
    assert bench(["init", str(other)]) == 0
    monkeypatch.chdir(other)
    assert load_bench_config().path == (other / "config/bench.yaml").resolve()
    monkeypatch.setenv(ENV, str(station))
    assert load_bench_config().path == (station / "config/bench.yaml").resolve()
    assert load_nightly_config().path == (station / "config/nightly.yaml").resolve()
    assert load_bench_config(other / "config/bench.yaml").path == (other / "config/bench.yaml").resolve()
    monkeypatch.setenv(ENV, str(tmp_path / "no-such-station"))
    with pytest.raises(InputError, match=f"{ENV}=.*no-such-station: no config/bench.yaml in that folder"):
        load_bench_config()


def test_without_a_station_the_shipped_default_is_read_but_never_written_through(elsewhere, capsys):
    loaded = load_bench_config()
    assert loaded.shipped and loaded.path == (shipped.config_dir() / "bench.yaml").resolve()
    assert loaded.config.simulated
    with pytest.raises(InputError, match="a run needs a station folder.*`bench init DIR` writes one"):
        loaded.runs_dir   # noqa: B018
    with pytest.raises(InputError, match="nightly results and history need"):
        load_nightly_config().results_dir   # noqa: B018
    procedure = shipped.procedures_dir() / "static_warmup.yaml"
    assert bench(["run", str(procedure), "--unit", "RL16-0042", "--unattended"]) == 2
    assert "bench init DIR" in capsys.readouterr().err
    assert not (elsewhere / "runs").exists()


def test_a_chamber_profile_path_is_relative_to_the_bench_config(station):
    own = station / "config/our_chamber.yaml"
    own.write_text((chamber_profile_dir() / "watlow_f4t.yaml").read_text())
    config = station / "config/bench.yaml"
    config.write_text(config.read_text().replace("profile: watlow_f4t", "profile: our_chamber.yaml"))
    assert load_bench_config(config).config.chamber.profile == str(own)
