"""Alerts through apprise to a JSON webhook the test serves on loopback: a run's end, its holds (the
same hold told once per hold_repeat_min), the nightly's verdict; each names station, unit, what
happened and what to do."""

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from bench.config import load_bench_config
from bench.engine.alerts import Notifier, RunAlerts, tell_night
from bench.engine.start import start_run
from bench.yamlfile import InputError
from tests.conftest import SHORT_SWEEP, UNIT, long_record, write_bench_config
from tests.support.bench_runs import RECORD_STEP, BenchRun


@pytest.fixture
def receiver():
    """A webhook on 127.0.0.1 that keeps every JSON body posted to it."""
    received: list[dict] = []

    class Hook(BaseHTTPRequestHandler):
        def do_POST(self):
            received.append(json.loads(self.rfile.read(int(self.headers["Content-Length"]))))
            self.send_response(200)
            self.end_headers()

        def log_message(self, *args):
            pass
    server = ThreadingHTTPServer(("127.0.0.1", 0), Hook)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield f"json://127.0.0.1:{server.server_address[1]}/", received
    server.shutdown()


def with_alerts(config, url: str, **extra) -> None:
    settings = ", ".join(f"{k}: {v}" for k, v in {"urls": f"[{json.dumps(url)}]", **extra}.items())
    with open(config, "a") as f:
        f.write(f"alerts: {{{settings}}}\n")


def test_a_run_tells_its_end_with_station_unit_and_what_to_do(tmp_path, receiver):
    url, received = receiver
    config = write_bench_config(tmp_path)
    with_alerts(config, url)
    (tmp_path / "sweep.yaml").write_text(SHORT_SWEEP)
    loaded = load_bench_config(config)
    outcome = start_run(loaded, tmp_path / "sweep.yaml", UNIT)
    assert outcome.status == "completed"
    assert [m["title"] for m in received] == [f"{loaded.config.station} {UNIT}: run completed"]
    body = received[0]["message"]
    assert f"Station {loaded.config.station}, unit {UNIT}." in body
    assert "What to do: nothing at the bench: fit and report" in body and str(outcome.run_dir) in body


def test_the_same_hold_is_told_once_per_hold_repeat_time(tmp_path, receiver):
    url, received = receiver
    run = BenchRun(tmp_path, long_record(steps=3, minutes=20))   # 0.6 wall s a step: time for a poll to see each alarm
    try:
        notifier = Notifier([url])
        run.runner.listeners.append(RunAlerts(notifier, "bench-1", UNIT, run.run_dir, hold_repeat_s=3600).on_event)
        for step in (RECORD_STEP, RECORD_STEP + 2):   # the chamber alarms twice
            run.during_step(step, run.fault_until_held("chamber_alarm_code", 5, 0, "chamber_alarm"))
        assert run.runner.start().status == "completed"
        notifier.close()
    finally:
        run.close()
    holds = [e for e in run.runner.context.events if e["kind"] == "hold"]
    assert len(holds) == 2
    titles = [m["title"] for m in received]
    assert titles == [f"bench-1 {UNIT}: HOLD chamber_alarm", f"bench-1 {UNIT}: run completed"]
    assert "clear the alarm on the chamber's panel" in received[0]["message"]


def test_the_nightly_verdict_is_told_with_what_a_person_does(tmp_path, receiver):
    url, received = receiver
    tell_night([url], "bench-1", UNIT, "CONDITIONAL PASS", "drift 0.049 deg/h, U 0.004", tmp_path / "summary.txt")
    assert received[0]["title"] == f"bench-1 {UNIT}: nightly CONDITIONAL PASS"
    assert "bench sign" in received[0]["message"] and str(tmp_path / "summary.txt") in received[0]["message"]


def test_alert_urls_come_from_the_config_and_a_file_beside_it(tmp_path):
    config = write_bench_config(tmp_path)
    (tmp_path / "alert_urls.txt").write_text("# the lab's Teams channel\nmsteams://a/b/c\n\n")
    with_alerts(config, "json://127.0.0.1:9/", urls_file="alert_urls.txt")
    assert load_bench_config(config).alert_urls() == ["json://127.0.0.1:9/", "msteams://a/b/c"]


def test_an_unreadable_alert_urls_file_is_bad_input_naming_the_field(tmp_path):
    config = write_bench_config(tmp_path)
    with_alerts(config, "json://127.0.0.1:9/", urls_file="missing.txt")
    with pytest.raises(InputError, match="alerts.urls_file: cannot read .*missing.txt"):
        load_bench_config(config).alert_urls()


def test_a_receiver_that_is_down_costs_a_warning_not_the_run(caplog):
    notifier = Notifier(["json://127.0.0.1:9/"])   # port 9 (discard): nothing listens
    notifier.send("bench-1: run completed", "body")
    notifier.close()
    assert "not delivered" in caplog.text or "not sent" in caplog.text
