"""The wheel a lab PC installs, as it would: built from this tree, installed in a fresh virtual environment,
`bench init` of a station folder and a short simulated run started from another directory, the recording
in the station's runs folder. Offline: no build isolation, no index (the wheel's dependencies are this test
environment's, seen by the fresh one through a .pth file; `venv --system-site-packages` would give the base
interpreter's, not this environment's)."""

import json
import os
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# What a wheel is built from; anything else in the tree (tests, docs, runs) must not be needed.
SOURCES = ("pyproject.toml", "README.md", "bench", "drivers", "compensation", "reports", "config", "procedures")
PACKAGES = ("bench", "drivers", "compensation", "reports")
SHIPPED = {  # repo file -> where the wheel carries it
    **{f"config/{n}": f"bench/shipped_config/{n}" for n in ("bench.yaml", "bench_loopback.yaml", "nightly.yaml",
                                                          "world_sim.yaml", "foxglove_layout.json",
                                                          "bench_revised.yaml", "world_sim_revised.yaml",
                                                          "bench_logger.yaml", "world_sim_placement.yaml",
                                                          "bench_daq.yaml", "nightly_datasheet.yaml")},
    "config/unit_types.yaml": "reports/shipped_config/unit_types.yaml",
    **{f"config/chamber_profiles/{p.name}": f"drivers/shipped_profiles/{p.name}"
       for p in (REPO / "config/chamber_profiles").glob("*.yaml")},
    **{f"config/logger_profiles/{p.name}": f"drivers/shipped_logger_profiles/{p.name}"
       for p in (REPO / "config/logger_profiles").glob("*.yaml")},
    **{f"procedures/{p.name}": f"bench/shipped_procedures/{p.name}" for p in (REPO / "procedures").glob("*.yaml")},
    # the status page's own files: bench serve serves them from the package (lab PCs are often offline)
    **{f"bench/web/static/{p.name}": f"bench/web/static/{p.name}" for p in (REPO / "bench/web/static").iterdir()},
}


def _run(*args, cwd: Path, env: dict | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    done = subprocess.run([str(a) for a in args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, f"{args}: exit {done.returncode}\n{done.stdout}\n{done.stderr}"
    return done


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel, built from a copy of the tree (a stale build/ folder in the clone cannot leak into it)."""
    tmp = tmp_path_factory.mktemp("wheel")
    source = tmp / "source"
    source.mkdir()
    for name in SOURCES:
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, source / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(REPO / name, source / name)
    _run(sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q",
         "-w", tmp / "dist", source, cwd=tmp, timeout=300)
    (built,) = (tmp / "dist").glob("gyrobench-*.whl")
    return built


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory) -> Path:
    """A fresh virtual environment with the wheel installed (dependencies: this environment's)."""
    root = tmp_path_factory.mktemp("venv") / "lab-pc"
    _run(sys.executable, "-m", "venv", "--without-pip", root, cwd=root.parent)
    (fresh_site,) = (root / "lib").glob("python*/site-packages")
    (fresh_site / "test-environment.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    python = root / "bin" / "python"
    # -I: install even though the test environment's (editable) gyrobench is visible through the .pth
    _run(python, "-m", "pip", "install", "-q", "--no-deps", "--no-index", "--ignore-installed", wheel,
         cwd=root.parent, timeout=300)
    return root


def _clean_env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "GYROBENCH_STATION", "VIRTUAL_ENV")}
    return {**env, **extra}


def test_the_wheel_carries_every_module_and_every_shipped_file(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    modules = {str(p.relative_to(REPO)) for package in PACKAGES for p in (REPO / package).rglob("*.py")}
    assert modules - names == set()
    assert {target for target in SHIPPED.values()} - names == set()
    assert not [n for n in names if n.startswith(("tests/", "benchmarks/", "config/", "procedures/"))]
    for source, target in SHIPPED.items():
        assert zipfile.ZipFile(wheel).read(target) == (REPO / source).read_bytes(), target


def test_a_lab_pc_installs_the_wheel_writes_a_station_and_records_into_it(venv, tmp_path):
    work = tmp_path / "somewhere-else"
    work.mkdir()
    python, bench = venv / "bin" / "python", venv / "bin" / "bench"
    where = _run(python, "-c", "import bench, drivers, reports; print(bench.__file__)", cwd=work, env=_clean_env())
    assert Path(where.stdout.strip()).is_relative_to(venv), where.stdout

    station = tmp_path / "lab"
    init = _run(bench, "init", station, cwd=work, env=_clean_env())
    assert f"next: cd {station} && bench check" in init.stdout
    # the lab names its bench (the lock is per station name, and other runs share this machine)
    config = station / "config" / "bench.yaml"
    config.write_text(config.read_text().replace("station: sim-bench-1", f"station: test-install-{os.getpid()}"))

    validated = _run(bench, "validate", "procedures/static_warmup.yaml", cwd=station, env=_clean_env())
    assert "limits OK" in validated.stdout
    done = _run(bench, "run", station / "procedures" / "static_warmup.yaml", "--unit", "RL16-0042", "--unattended",
                "--duration-scale", "0.02", "--speed", "5000", cwd=work, env=_clean_env(GYROBENCH_STATION=str(station)))
    assert "run completed" in done.stdout
    (run_dir,) = (station / "runs" / "RL16-0042").glob("*_static_warmup")
    assert (run_dir / "recording.mcap").stat().st_size > 10_000
    journal = [json.loads(line) for line in (run_dir / "journal.jsonl").read_text().splitlines()]
    assert journal[-1]["event"] == "run_end" and journal[-1]["status"] == "completed"
    assert not (work / "runs").exists()
