"""`bench sync` against a real PostgreSQL and a real S3 API: idempotent, resumable, concurrent, refusing
what does not match its hash."""

import hashlib
import signal
import subprocess
import sys
import time

import boto3

from bench.nightly.config import load_nightly_config
from bench.store.objects import object_key
from bench.store.sync import sync, sync_after_night

from .stations import add_night, bench, count, history_of, make_station

FILES_PER_NIGHT = 5   # two recordings, calibration.json, report.pdf, report.summary.json


def objects_in(store) -> list[str]:
    s3 = boto3.client("s3", endpoint_url=store.endpoint)
    return [o["Key"] for page in s3.get_paginator("list_objects_v2").paginate(Bucket=store.bucket)
            for o in page.get("Contents", [])]


def test_a_sync_pushes_every_night_with_its_files_and_a_second_pushes_nothing(tmp_path, store):
    nightly = make_station(tmp_path / "a", "bench-a", store)
    for day in (1, 2, 3):
        add_night(nightly, "RL16-0101", day)
    first = bench("sync", "--config", nightly, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert "3 night(s) pushed" in first.stdout
    assert count(store, "SELECT count(*) FROM nights") == 3
    assert count(store, "SELECT count(*) FROM night_files") == 3 * FILES_PER_NIGHT
    assert len(objects_in(store)) == count(store, "SELECT count(*) FROM files") == 3 * FILES_PER_NIGHT
    assert count(store, "SELECT count(*) FROM measured_values WHERE expanded_uncertainty = 0.004") == 3
    assert count(store, "SELECT count(*) FROM runs WHERE procedure_sha256 IS NOT NULL") == 6
    assert count(store, "SELECT count(*) FROM calibrations WHERE covariance -> 'order' ->> 0 = 'K1'") == 3
    again = bench("sync", "--config", nightly, cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert "0 night(s) pushed" in again.stdout and "0 file(s) uploaded" in again.stdout
    assert count(store, "SELECT count(*) FROM nights") == 3


def test_every_stored_object_holds_the_bytes_its_key_names(tmp_path, store):
    nightly = make_station(tmp_path / "a", "bench-a", store)
    night = add_night(nightly, "RL16-0101", 1)
    sync(history_of(nightly), store)
    s3 = boto3.client("s3", endpoint_url=store.endpoint)
    pdf = open(night.report_path, "rb").read()
    stored = s3.get_object(Bucket=store.bucket, Key=object_key(hashlib.sha256(pdf).hexdigest()))["Body"].read()
    assert stored == pdf


def test_two_stations_syncing_at_once_lose_and_duplicate_nothing(tmp_path, store):
    """Two benches, and each bench twice (the nightly's sync and a person's), all at the same time."""
    configs = [make_station(tmp_path / name, f"bench-{name}", store) for name in ("a", "b")]
    for config, unit in zip(configs, ("RL16-0101", "RL16-0202"), strict=True):
        for day in range(1, 7):
            add_night(config, unit, day)
    syncs = [subprocess.Popen([sys.executable, "-m", "bench.cli", "sync", "--config", str(c)], cwd=tmp_path,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for c in configs * 2]
    results = [p.communicate(timeout=180) + (p.returncode,) for p in syncs]
    assert [code for _, _, code in results] == [0, 0, 0, 0], "\n".join(out + err for out, err, _ in results)
    assert count(store, "SELECT count(*) FROM nights") == 12
    assert count(store, "SELECT count(DISTINCT (station, unit)) FROM nights") == 2
    assert count(store, "SELECT count(*) FROM night_files") == 12 * FILES_PER_NIGHT
    assert count(store, "SELECT count(*) FROM measured_values") == 12
    assert len(objects_in(store)) == count(store, "SELECT count(*) FROM files") == 12 * FILES_PER_NIGHT


def test_a_sync_killed_midway_leaves_whole_nights_and_the_next_one_completes(tmp_path, store):
    nightly = make_station(tmp_path / "a", "bench-a", store)
    nights = 30
    for day in range(1, nights + 1):
        add_night(nightly, "RL16-0101", day, recording_bytes=1_000_000)
    child = subprocess.Popen([sys.executable, "-m", "bench.cli", "sync", "--config", str(nightly)], cwd=tmp_path,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while count(store, "SELECT count(*) FROM nights") < 2:
        assert child.poll() is None and time.monotonic() < deadline, "the sync ended before it could be killed"
        time.sleep(0.02)
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=10)
    pushed = count(store, "SELECT count(*) FROM nights")
    assert 2 <= pushed < nights
    # what a killed sync left is whole: every pushed night has all its rows and files
    assert count(store, "SELECT count(*) FROM night_files") == pushed * FILES_PER_NIGHT
    assert count(store, "SELECT count(*) FROM runs") == pushed * 2
    again = bench("sync", "--config", nightly, cwd=tmp_path, timeout=300)
    assert again.returncode == 0, again.stderr
    assert f"{nights - pushed} night(s) pushed" in again.stdout
    assert count(store, "SELECT count(*) FROM nights") == nights
    assert count(store, "SELECT count(*) FROM night_files") == nights * FILES_PER_NIGHT
    assert len(objects_in(store)) == count(store, "SELECT count(*) FROM files") == nights * FILES_PER_NIGHT


def test_a_bench_offline_for_nights_keeps_its_verdicts_and_catches_up(tmp_path, store, caplog):
    nightly = make_station(tmp_path / "a", "bench-a", store)
    bench_yaml = nightly.parent / "bench.yaml"
    online = bench_yaml.read_text()
    bench_yaml.write_text(online.replace(store.url, "postgresql://lab@127.0.0.1:9/lab"))   # nothing listens
    for day in range(1, 6):
        add_night(nightly, "RL16-0101", day)
        assert sync_after_night(load_nightly_config(nightly)) is None   # logged, never raised
    assert caplog.text.count("the next `bench sync` pushes it") == 5
    assert count(store, "SELECT count(*) FROM nights") == 0
    bench_yaml.write_text(online)   # the network is back
    report = sync_after_night(load_nightly_config(nightly))
    assert report.nights_pushed == 5 and not report.refused
    assert count(store, "SELECT count(*) FROM nights WHERE station = 'bench-a'") == 5


def test_an_unreachable_store_is_said_with_exit_code_6(tmp_path, store):
    nightly = make_station(tmp_path / "a", "bench-a", store)
    add_night(nightly, "RL16-0101", 1)
    done = bench("sync", "--config", nightly, "--store", "postgresql://lab@127.0.0.1:9/lab", cwd=tmp_path)
    assert done.returncode == 6
    assert "OperationalError" in done.stderr and "run `bench sync` again" in done.stderr


def test_a_file_changed_since_the_night_is_refused_and_the_other_nights_pushed(tmp_path, store):
    nightly = make_station(tmp_path / "a", "bench-a", store)
    tampered = add_night(nightly, "RL16-0101", 1)
    add_night(nightly, "RL16-0101", 2)
    with open(tampered.calibration.path, "a") as f:
        f.write(" ")   # one byte more than the bench recorded
    done = bench("sync", "--config", nightly, cwd=tmp_path)
    assert done.returncode == 2
    assert f"refused: night {tampered.started_utc} of RL16-0101: {tampered.calibration.path}" in done.stdout
    assert f"the bench recorded {tampered.calibration.sha256}" in done.stdout
    assert count(store, "SELECT count(*) FROM nights") == 1
    assert count(store, "SELECT count(*) FROM nights WHERE started_utc = %s", tampered.started_utc) == 0


def test_an_object_that_does_not_match_its_hash_is_refused_never_overwritten(tmp_path, store):
    nightly = make_station(tmp_path / "a", "bench-a", store)
    night = add_night(nightly, "RL16-0101", 1)
    pdf = open(night.report_path, "rb").read()
    key = object_key(hashlib.sha256(pdf).hexdigest())
    s3 = boto3.client("s3", endpoint_url=store.endpoint)
    s3.put_object(Bucket=store.bucket, Key=key, Body=b"%PDF-1.4 someone else's bytes")
    report = sync(history_of(nightly), store)
    [refused] = report.refused
    assert f"s3://{store.bucket}/{key}" in refused and "tampered or damaged" in refused
    assert s3.get_object(Bucket=store.bucket, Key=key)["Body"].read() == b"%PDF-1.4 someone else's bytes"
    assert count(store, "SELECT count(*) FROM nights") == 0
    assert count(store, "SELECT count(*) FROM files WHERE object_key = %s", key) == 0


def test_a_signature_given_after_the_night_reaches_the_store_on_the_next_sync(tmp_path, store):
    from bench.nightly.history import History, Signature
    nightly = make_station(tmp_path / "a", "bench-a", store)
    night = add_night(nightly, "RL16-0101", 1)
    sync(history_of(nightly), store)
    with History(history_of(nightly)) as h:
        h.record_signature(Signature(night.report_id, "CONDITIONAL PASS", "accept", "A. Auditor",
                                     "2026-12-02T09:00:00Z", "U from a short run", "0" * 64))
    assert sync(history_of(nightly), store).signatures == 1
    assert sync(history_of(nightly), store).signatures == 0
    assert count(store, "SELECT count(*) FROM signatures WHERE signed_by = 'A. Auditor'") == 1


def test_a_network_drop_midway_ends_the_sync_and_the_next_one_resumes(tmp_path, store):
    """The object store's link cut while the sync runs (a loopback proxy closing every connection)."""
    import threading
    from urllib.parse import urlsplit

    from tests.support.link_proxy import LinkProxy
    proxy = LinkProxy(urlsplit(store.endpoint).port)
    via_proxy = store.model_copy(update={"endpoint": f"http://127.0.0.1:{proxy.port}"})
    nightly = make_station(tmp_path / "a", "bench-a", via_proxy)
    nights = 12
    for day in range(1, nights + 1):
        add_night(nightly, "RL16-0101", day, recording_bytes=500_000)
    failure = []

    def run():
        try:
            sync(history_of(nightly), via_proxy)
        except Exception as exc:   # noqa: BLE001 - what the sync raised is the assertion
            failure.append(exc)

    worker = threading.Thread(target=run)
    worker.start()
    deadline = time.monotonic() + 120
    while count(store, "SELECT count(*) FROM nights") < 2:
        assert worker.is_alive() and time.monotonic() < deadline, "the sync ended before the link was cut"
        time.sleep(0.02)
    proxy.cut()
    worker.join(timeout=120)
    assert failure and "Error" in type(failure[0]).__name__
    pushed = count(store, "SELECT count(*) FROM nights")
    assert pushed < nights
    assert count(store, "SELECT count(*) FROM night_files") == pushed * FILES_PER_NIGHT   # whole nights only
    proxy.restore()
    report = sync(history_of(nightly), via_proxy)
    assert report.nights_pushed == nights - pushed and not report.refused
    assert len(objects_in(store)) == count(store, "SELECT count(*) FROM files") == nights * FILES_PER_NIGHT
    proxy.close()


def test_a_night_whose_report_id_is_another_benchs_is_refused_the_rest_pushed(tmp_path, store):
    from dataclasses import replace

    from bench.nightly.history import History
    a = make_station(tmp_path / "a", "bench-a", store)
    b = make_station(tmp_path / "b", "bench-b", store)
    night = add_night(a, "RL16-0101", 1)
    add_night(b, "RL16-0202", 2)
    with History(history_of(b)) as h:   # a copied history row: bench b claims bench a's report
        h.record_night(replace(night, station="bench-b", runs=(), calibration=None, report_path=None))
    assert not sync(history_of(a), store).refused
    report = sync(history_of(b), store)
    [refused] = report.refused
    assert "the store refused it" in refused and night.report_id in refused
    assert report.nights_pushed == 1
    assert count(store, "SELECT count(*) FROM nights WHERE report_id = %s", night.report_id) == 1
