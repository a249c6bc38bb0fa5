"""Without a cluster: the completeness check, input discovery, and one task run in-process."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from posefix_ray.driver import UsageError, check_names, find_inputs
from posefix_ray.layout import LogPaths, output_incomplete, why_incomplete
from posefix_ray.task import error_reason, process_log


@pytest.fixture(scope="module")
def one_log(logs, tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("one")
    p = folder / "a.mcap"
    shutil.copyfile(logs / "log000.mcap", p)
    return p


def test_task_commits_output_then_summary(posefix_bin, one_log, tmp_path):
    r = process_log(str(one_log), str(tmp_path), str(posefix_bin), run_id="r1")
    assert r["status"] == "done", r
    paths = LogPaths.of(one_log, tmp_path)
    assert why_incomplete(paths, str(posefix_bin)) is None
    s = json.loads(paths.summary.read_text())
    assert s["output"] == "a.mcap"
    assert s["posefix_ray"]["run_id"] == "r1"
    assert s["posefix_ray"]["output_bytes"] == paths.output.stat().st_size
    assert s["scans"] > 0
    assert len(r["attempts"]) == 1
    # nothing but the two results: no temp names, the attempt's staging folder is gone
    leftovers = sorted(p.name for p in tmp_path.rglob("*") if p.is_file())
    assert leftovers == ["a.mcap", "a.summary.json", f"attempt-{r['attempt']}.json"]
    assert list(paths.staging.iterdir()) == [paths.staging / f"attempt-{r['attempt']}.json"]

    # the same run again (a retry after a commit whose result was lost): not redone
    again = process_log(str(one_log), str(tmp_path), str(posefix_bin), run_id="r1", force=True)
    assert again["status"] == "done" and again["summary_data"]["posefix_ray"]["attempt"] == r["attempt"]
    # another run with force: redone
    forced = process_log(str(one_log), str(tmp_path), str(posefix_bin), run_id="r2", force=True)
    assert forced["status"] == "done"
    assert json.loads(paths.summary.read_text())["posefix_ray"]["run_id"] == "r2"


def test_log_failure_is_a_result_with_a_reason(posefix_bin, tmp_path):
    bad = tmp_path / "in" / "bad.mcap"
    bad.parent.mkdir()
    bad.write_bytes(b"this is not an MCAP file at all" * 10)
    r = process_log(str(bad), str(tmp_path / "out"), str(posefix_bin), run_id="r")
    assert r["status"] == "failed" and r["exit_code"] == 1, r
    assert "{path}" in r["reason"] or r["reason"], r
    assert str(bad) not in r["reason"]
    assert not LogPaths.of(bad, tmp_path / "out").output.exists()
    assert not LogPaths.of(bad, tmp_path / "out").summary.exists()


def test_missing_binary_is_a_failure_not_a_crash(one_log, tmp_path):
    r = process_log(str(one_log), str(tmp_path), "/nonexistent/posefix", run_id="r")
    assert r["status"] == "failed" and "not found" in r["reason"]


def test_incomplete_results_are_detected(posefix_bin, one_log, tmp_path):
    paths = LogPaths.of(one_log, tmp_path)
    assert "missing" in why_incomplete(paths, str(posefix_bin))
    assert process_log(str(one_log), str(tmp_path), str(posefix_bin), run_id="r")["status"] == "done"
    good = paths.output.read_bytes()

    paths.output.write_bytes(good[: len(good) // 2])  # truncated
    assert why_incomplete(paths, str(posefix_bin)) is not None
    written = json.loads(paths.summary.read_text())["messages_written"]
    assert "truncated" in output_incomplete(str(posefix_bin), paths.output, written)

    paths.output.write_bytes(good[:-8] + b"\0" * 8)  # same size, footer magic gone
    assert "magic" in why_incomplete(paths, str(posefix_bin))

    paths.output.write_bytes(good)
    assert why_incomplete(paths, str(posefix_bin)) is None
    # the count of the summary is the output's
    assert "its summary says" in output_incomplete(str(posefix_bin), paths.output, written + 1)
    assert "not checked" in output_incomplete(None, paths.output, written)
    s = json.loads(paths.summary.read_text())
    paths.summary.write_text(json.dumps({**s, "output": "other.mcap"}))
    assert "names output" in why_incomplete(paths, str(posefix_bin))
    paths.summary.write_text("{ not json")
    assert "not a JSON object" in why_incomplete(paths, str(posefix_bin))
    paths.summary.write_text(json.dumps(s))
    assert why_incomplete(paths, str(posefix_bin)) is None
    one_log.touch()  # the input changed after its output was written
    assert "changed" in why_incomplete(paths, str(posefix_bin))


def test_find_inputs_files_folders_globs(tmp_path):
    (tmp_path / "a").mkdir()
    for n in ("a/x.mcap", "a/y.mcap", "a/notes.txt", "z.mcap"):
        (tmp_path / n).write_bytes(b"")
    found = find_inputs([str(tmp_path / "a"), str(tmp_path / "*.mcap"), str(tmp_path / "a/x.mcap")])
    assert [p.name for p in found] == ["x.mcap", "y.mcap", "z.mcap"]
    with pytest.raises(UsageError):
        find_inputs([str(tmp_path / "missing")])
    with pytest.raises(UsageError):
        find_inputs([str(tmp_path / "*.nothing")])
    (tmp_path / "b").mkdir()
    (tmp_path / "b/x.mcap").write_bytes(b"")
    with pytest.raises(UsageError, match="more than once"):
        check_names(find_inputs([str(tmp_path / "a"), str(tmp_path / "b")]), tmp_path / "out")


def test_outputs_inside_an_input_folder_are_not_inputs(tmp_path):
    # as `posefix run logs -o logs/corrected` does: a rerun does not take last run's outputs
    logs, out = tmp_path / "logs", tmp_path / "logs" / "corrected"
    (logs / "day1").mkdir(parents=True)
    out.mkdir()
    for n in ("a.mcap", "day1/b.mcap", "corrected/a.mcap", "corrected/b.mcap"):
        (logs / n).write_bytes(b"")
    found = find_inputs([str(logs)], recursive=True, out_dir=out)
    assert [p.relative_to(logs).as_posix() for p in found] == ["a.mcap", "day1/b.mcap"]
    # without the output folder named, everything below is an input
    assert len(find_inputs([str(logs)], recursive=True)) == 4
    # the output folder itself as an input is refused: its logs' outputs would overwrite them
    with pytest.raises(UsageError, match="overwrite"):
        check_names(find_inputs([str(out)], out_dir=out), out)


def test_error_reason_drops_paths_and_numbers():
    msg = "posefix: error: scan 1042 at log time 1700000012.300 s in /data/in/x.mcap: bad ranges\n"
    assert error_reason(msg, ["/data/in/x.mcap"]) == "scan N at log time N s in {path}: bad ranges"


def test_extra_posefix_options_reach_posefix(posefix_bin, one_log, tmp_path):
    r = process_log(str(one_log), str(tmp_path / "ok"), str(posefix_bin), run_id="r",
                    extra_args=["--method", "lecture", "--mode", "estimate", "--threads", "1"])
    assert r["status"] == "done", r
    bad = process_log(str(one_log), str(tmp_path / "bad"), str(posefix_bin), run_id="r",
                      extra_args=["--no-such-option"])
    assert bad["status"] == "failed" and bad["exit_code"] == 2, bad


def test_cli_usage_errors_exit_2(tmp_path, capsys):
    from posefix_ray.cli import main

    assert main([str(tmp_path / "missing.mcap"), "-o", str(tmp_path / "out")]) == 2
    assert "no such file" in capsys.readouterr().err
