"""On a real two-node Ray cluster (see conftest.py): exactly once, a node killed mid-run,
resume, force, and a log's own failure."""

from __future__ import annotations

import json
import shutil
import stat
import sys
import time
from pathlib import Path


from conftest import N_LOGS, read_report
from posefix_ray.layout import STAGING_DIR, LogPaths, why_incomplete


def timing(name: str, report: dict) -> None:
    t = report["throughput"]
    print(
        f"\n[{name}] {report['logs']['total']} logs, done {report['logs']['done']}, "
        f"skipped {report['logs']['skipped']}, failed {report['logs']['failed']}, "
        f"retries {report['retries']}, wall {report['wall_time_s']} s, "
        f"{t['logs_per_s']} logs/s, {t['scans_per_s']} scans/s "
        f"({t['scans_per_s_per_cpu']} per CPU), posefix busy {t['posefix_busy_s']} s",
        file=sys.stderr,
    )


def assert_exactly_once(logs: Path, out: Path, report: dict, posefix_bin: Path) -> None:
    """Every log has one complete output and one summary naming it; nothing else is left."""
    inputs = sorted(logs.glob("*.mcap"))
    entries = report["entries"]
    assert sorted(e["input"] for e in entries) == sorted(str(p) for p in inputs)
    assert len({e["input"] for e in entries}) == len(entries), "duplicate results"
    expected = {"posefix-ray-report.json"}
    for p in inputs:
        paths = LogPaths.of(p, out)
        assert why_incomplete(paths, str(posefix_bin)) is None, why_incomplete(paths, str(posefix_bin))
        s = json.loads(paths.summary.read_text())
        assert s["input"] == str(p)
        expected |= {paths.output.name, paths.summary.name}
    found = {p.name for p in out.iterdir()}
    assert found == expected, f"unexpected files: {sorted(found - expected)}"
    assert not (out / STAGING_DIR).exists(), "staging left behind"
    for e in entries:
        if e["status"] == "done":
            s = json.loads(Path(e["summary"]).read_text())
            assert e["scans"] == s["scans"] and e["scans_corrected"] == s["scans_corrected"]
    ran = [e for e in entries if e["status"] == "done"]
    assert report["scans_corrected"] == sum(e["scans_corrected"] for e in ran)


def assert_all_done(report: dict) -> None:
    logs = dict(report["logs"])
    # posefix exit 3 (done, with warnings) is a success; simulated logs may give some
    warned = sum(1 for e in report["entries"] if e["exit_code"] == 3)
    assert logs.pop("done_with_warnings") == warned
    assert logs == {"total": N_LOGS, "done": N_LOGS, "failed": 0, "skipped": 0}


def ok(rc: int) -> bool:
    return rc in (0, 3)


def test_many_logs_each_processed_exactly_once(cluster, logs, posefix_bin, tmp_path):
    out = tmp_path / "out"
    rc, _, err = cluster.run_driver(logs, "-o", out, "--posefix", posefix_bin)
    assert ok(rc), err
    report = read_report(out)
    timing("exactly once", report)
    assert_all_done(report)
    assert report["retries"] == 0 and report["errors_by_reason"] == {}
    assert report["cluster"]["nodes"] == 2
    assert_exactly_once(logs, out, report, posefix_bin)
    assert all(e["attempts"] == 1 for e in report["entries"])
    # SPREAD: both nodes did work
    nodes = {e["node_id"] for e in report["entries"]}
    assert nodes == {cluster.node_ids["head"], cluster.node_ids["node2"]}, nodes


def test_rerun_skips_complete_force_redoes_corrupt_redone(cluster, logs, posefix_bin, tmp_path):
    out = tmp_path / "out"
    rc, _, err = cluster.run_driver(logs, "-o", out, "--posefix", posefix_bin, "-q")
    assert ok(rc), err
    first = read_report(out)
    assert first["logs"]["done"] == N_LOGS
    mtimes = {p.name: p.stat().st_mtime_ns for p in out.glob("*.mcap")}

    rc, _, err = cluster.run_driver(logs, "-o", out, "--posefix", posefix_bin)
    assert ok(rc), err
    second = read_report(out)
    timing("rerun", second)
    assert second["logs"]["skipped"] == N_LOGS and second["logs"]["done"] == 0
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.mcap")} == mtimes
    assert all(e["scans"] for e in second["entries"]), "skipped entries keep their figures"

    # damage three logs' results in three ways: each is redone, the rest skipped
    names = sorted(p.name for p in logs.glob("*.mcap"))[:3]
    paths = [LogPaths.of(logs / n, out) for n in names]
    data = paths[0].output.read_bytes()
    paths[0].output.write_bytes(data[: len(data) - 100])  # truncated output
    paths[1].summary.write_text('{"scans": ')  # summary cut short
    paths[2].summary.unlink()  # output without a summary: an interrupted commit
    rc, _, err = cluster.run_driver(logs, "-o", out, "--posefix", posefix_bin)
    assert ok(rc), err
    third = read_report(out)
    timing("repair", third)
    assert third["logs"]["done"] == 3 and third["logs"]["skipped"] == N_LOGS - 3
    redone = sorted(Path(e["input"]).name for e in third["entries"] if e["status"] == "done")
    assert redone == names
    assert sum(third["redone_because"].values()) == 3, third["redone_because"]
    assert_exactly_once(logs, out, third, posefix_bin)

    rc, _, err = cluster.run_driver(logs, "-o", out, "--posefix", posefix_bin, "--force")
    assert ok(rc), err
    forced = read_report(out)
    timing("force", forced)
    assert forced["logs"]["done"] == N_LOGS and forced["logs"]["skipped"] == 0
    assert_exactly_once(logs, out, forced, posefix_bin)
    assert all(p.stat().st_mtime_ns != mtimes[p.name] for p in out.glob("*.mcap"))


def test_a_failing_log_is_reported_not_retried(cluster, logs, posefix_bin, tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    for n in ("good1.mcap", "good2.mcap"):
        shutil.copyfile(logs / "log000.mcap", folder / n)
    # not MCAP at all (a damaged MCAP would be salvaged, exit 3): posefix fails it, exit 1
    (folder / "broken.mcap").write_bytes(b"PK\x03\x04 this is a zip, not a log" * 10)
    out = tmp_path / "out"
    rc, _, err = cluster.run_driver(folder, "-o", out, "--posefix", posefix_bin)
    assert rc == 1, err
    report = read_report(out)
    assert report["logs"]["done"] == 2 and report["logs"]["failed"] == 1
    [bad] = [e for e in report["entries"] if e["status"] == "failed"]
    assert bad["input"].endswith("broken.mcap") and bad["exit_code"] == 1
    assert bad["attempts"] == 1 and report["retries"] == 0
    assert list(report["errors_by_reason"].values()) == [1]
    assert "broken.mcap" not in next(iter(report["errors_by_reason"]))
    assert not (out / "broken.summary.json").exists()
    assert not (out / "broken.mcap").exists()


def slow_posefix(folder: Path, posefix: Path, delay_s: float) -> Path:
    """posefix behind a short sleep: a log takes long enough that the second node is surely
    busy with one when it is killed."""
    w = folder / "slow-posefix"
    w.write_text(f'#!/bin/sh\nsleep {delay_s}\nexec "{posefix}" "$@"\n')
    w.chmod(w.stat().st_mode | stat.S_IXUSR)
    return w


def in_flight_on(node_id: str, out: Path, within_s: float = 0.15) -> list:
    """Logs with an attempt started on ``node_id`` in the last ``within_s`` and no summary yet
    (still in the wrapper's sleep, so surely not about to commit)."""
    busy = []
    now = time.time()
    staging = out / STAGING_DIR
    for marker in staging.glob("*/attempt-*.json"):
        try:
            a = json.loads(marker.read_text())
        except (OSError, ValueError):
            continue
        name = marker.parent.name
        if (a.get("node_id") == node_id and now - a.get("started", 0) < within_s
                and not (out / f"{name}.summary.json").exists()):
            busy.append(name)
    return busy


def committed_on(node_id: str, out: Path) -> int:
    n = 0
    for s in out.glob("*.summary.json"):
        try:
            n += json.loads(s.read_text())["posefix_ray"]["node_id"] == node_id
        except (OSError, ValueError, KeyError):
            pass
    return n


def run_and_kill_node2(cluster, logs: Path, out: Path, posefix: Path, *args):
    """Run the driver; once node2 has committed a few logs and has just started another,
    SIGKILL node2 (raylet, agents, workers and their posefix). Node2 is started again after.
    Returns (exit code, stderr, logs in flight on node2, seconds from start to the kill)."""
    node2 = cluster.node_ids["node2"]
    t0 = time.monotonic()
    driver = cluster.driver(logs, "-o", out, "--posefix", posefix, *args)
    try:
        deadline = time.monotonic() + 300
        while True:
            busy = in_flight_on(node2, out) if committed_on(node2, out) >= 3 else []
            if busy:
                break
            assert driver.poll() is None, "driver ended before node2 could be killed"
            assert time.monotonic() < deadline, "node2 never got work"
            time.sleep(0.02)
        t_kill_unix = time.time()
        killed = cluster.kill("node2")
        t_kill = time.monotonic() - t0
        done_before = len(list(out.glob("*.summary.json")))
        print(f"\n[kill] killed node2 ({killed} processes) at {t_kill:.1f} s, {done_before} "
              f"logs committed, in flight there: {busy}", file=sys.stderr)
        _, err = driver.communicate(timeout=600)
    finally:
        if driver.poll() is None:
            driver.kill()
            driver.communicate()
        cluster.start_node2()  # later tests get their two nodes back
    return driver.returncode, err, busy, t_kill_unix


def test_second_node_killed_mid_run(cluster, logs, posefix_bin, tmp_path):
    out = tmp_path / "out"
    node2 = cluster.node_ids["node2"]
    slow = slow_posefix(tmp_path, posefix_bin, 0.3)
    rc, err, busy, t_kill = run_and_kill_node2(cluster, logs, out, slow, "--max-retries", "3")
    assert ok(rc), err
    report = read_report(out)
    timing("kill", report)
    assert_all_done(report)
    assert_exactly_once(logs, out, report, posefix_bin)
    assert report["retries"] >= 1, "the killed node's task was not retried"
    retried = [e for e in report["entries"] if e["attempts"] > 1]
    assert {Path(e["input"]).name[: -len(".mcap")] for e in retried} >= set(busy)
    for e in retried:
        # the attempts that died were node2's; the one that committed was not
        assert node2 in e["attempt_nodes"][:-1] and e["node_id"] != node2, e
        print(f"[kill] {Path(e['input']).name}: {e['attempts']} attempts; the retry started "
              f"{e['attempt_started'][-1] - t_kill:.1f} s after the kill (Ray queues it behind "
              f"the logs not yet started)", file=sys.stderr)


def test_node_killed_without_retries_fails_the_log_and_a_rerun_completes_it(
    cluster, logs, posefix_bin, tmp_path
):
    out = tmp_path / "out"
    slow = slow_posefix(tmp_path, posefix_bin, 0.3)
    rc, err, busy, _ = run_and_kill_node2(cluster, logs, out, slow, "--max-retries", "0")
    assert rc == 1, err
    report = read_report(out)
    timing("kill, no retries", report)
    failed = [e for e in report["entries"] if e["status"] == "failed"]
    assert {Path(e["input"]).name[: -len(".mcap")] for e in failed} == set(busy)
    assert report["logs"]["done"] == N_LOGS - len(failed) and report["retries"] == 0
    assert all("after 0 retries" in r for r in report["errors_by_reason"]), report["errors_by_reason"]
    for e in failed:  # nothing under the failed log's names, nothing half-written
        paths = LogPaths.of(Path(e["input"]), out)
        assert not paths.output.exists() and not paths.summary.exists()
    assert not (out / STAGING_DIR).exists()

    rc, _, err = cluster.run_driver(logs, "-o", out, "--posefix", posefix_bin)
    assert ok(rc), err
    again = read_report(out)
    assert again["logs"]["done"] == len(failed)
    assert again["logs"]["skipped"] == N_LOGS - len(failed)
    assert_exactly_once(logs, out, again, posefix_bin)
