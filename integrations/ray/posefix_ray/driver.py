"""The driver: find the logs, skip the complete ones, fan the rest out as Ray tasks, gather.

Ray owns scheduling and the retry of a task whose worker or node died (``max_retries``);
this module only decides what to submit and turns the results into one report.
"""

from __future__ import annotations

import glob
import os
import shutil
import time
import uuid
from collections import Counter
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Sequence

from .layout import STAGING_DIR, LogPaths, log_name, read_summary, why_incomplete, write_json_atomically
from .task import list_attempts, process_log

REPORT_VERSION = 1


class UsageError(Exception):
    """Bad arguments: the CLI exits 2."""


class ClusterError(Exception):
    """No cluster to run on: the CLI exits 1 before any log is touched."""


def find_inputs(
    specs: Iterable[str], recursive: bool = False, out_dir: Optional[Path] = None
) -> List[Path]:
    """Files, folders (their ``*.mcap``) and glob patterns, deduplicated, in a stable order.

    A folder's files inside ``out_dir`` are not inputs: the outputs of an earlier run with the
    output folder inside an input folder (as ``posefix run`` does).
    """
    found: List[Path] = []
    excluded = os.path.realpath(out_dir) if out_dir is not None else None

    def outside(p: Path, folder: str) -> bool:
        real = os.path.realpath(p)
        if excluded is None or excluded == os.path.realpath(folder):
            return True  # the output folder given as the input: refused by check_names
        return os.path.commonpath([real, excluded]) != excluded

    for spec in specs:
        if any(c in spec for c in "*?["):
            matches = sorted(glob.glob(spec, recursive=True))
            if not matches:
                raise UsageError(f"{spec}: no file matches")
            found.extend(Path(m) for m in matches if Path(m).is_file())
        elif Path(spec).is_dir():
            pattern = "**/*.mcap" if recursive else "*.mcap"
            found.extend(
                sorted(p for p in Path(spec).glob(pattern) if p.is_file() and outside(p, spec))
            )
        elif Path(spec).is_file():
            found.append(Path(spec))
        else:
            raise UsageError(f"{spec}: no such file or folder")
    seen = set()
    unique = []
    for p in found:
        key = os.path.realpath(p)
        if key not in seen:
            seen.add(key)
            unique.append(Path(os.path.abspath(p)))
    return unique


def check_names(inputs: Sequence[Path], out_dir: Path) -> None:
    by_name: Dict[str, List[Path]] = {}
    for p in inputs:
        by_name.setdefault(log_name(p), []).append(p)
        if os.path.realpath(LogPaths.of(p, out_dir).output) == os.path.realpath(p):
            raise UsageError(f"{p}: its output would overwrite it; choose another -o folder")
    clashes = {n: ps for n, ps in by_name.items() if len(ps) > 1}
    if clashes:
        name, ps = sorted(clashes.items())[0]
        raise UsageError(
            f"{len(clashes)} log name(s) occur more than once, e.g. {name}: "
            + ", ".join(str(p) for p in ps)
            + " (their outputs would collide in one folder)"
        )


def _make_remote(max_retries: int, cpus_per_task: float, spread: bool):
    import ray

    remote = ray.remote(
        num_cpus=cpus_per_task,
        max_retries=max_retries,  # system failures: worker or node died
        retry_exceptions=False,  # a log's own failure comes back as a result, not raised
    )(process_log)
    if spread:
        return remote.options(scheduling_strategy="SPREAD")
    return remote


def _failure_from_exception(paths: LogPaths, exc: BaseException, max_retries: int) -> dict:
    """A task that Ray gave up on: its worker or node died on every one of its attempts
    (``WorkerCrashedError``, ``NodeDiedError``, ...), or the task itself raised (a bug)."""
    name = type(exc).__name__
    cause = getattr(exc, "cause", None)
    if name.startswith("RayTaskError") and cause is not None:
        reason = f"task raised {type(cause).__name__}"
    else:
        reason = f"{name} (after {max_retries} retries)"
    return {
        "input": str(paths.input),
        "output": str(paths.output),
        "summary": str(paths.summary),
        "status": "failed",
        "exit_code": None,
        "reason": reason,
        "detail": str(exc)[-2000:],
        "attempts": list_attempts(paths.staging),
    }


def _entry(result: dict) -> dict:
    """One per-log line of the report from a task result."""
    s = result.get("summary_data") or {}
    attempts = result.get("attempts") or []
    entry = {
        "input": result["input"],
        "output": result["output"] if result["status"] != "failed" else None,
        "summary": result["summary"] if result["status"] != "failed" else None,
        "status": result["status"],
        "exit_code": result.get("exit_code"),
        "attempts": len(attempts),
        "attempt_nodes": [a.get("node_id") for a in attempts],
        "attempt_started": [a.get("started") for a in attempts],
        "node_id": (s.get("posefix_ray") or {}).get("node_id", result.get("node_id")),
        "scans": s.get("scans"),
        "scans_corrected": s.get("scans_corrected"),
        "skipped_scans": s.get("skipped") or {},
        "warnings": s.get("warnings") or [],
        "posefix_s": (s.get("posefix_ray") or {}).get("posefix_s", result.get("posefix_s")),
    }
    if result["status"] == "failed":
        entry["reason"] = result.get("reason")
        if result.get("stderr") or result.get("detail"):
            entry["detail"] = (result.get("stderr") or result.get("detail") or "")[-2000:]
    return entry


def _skipped_entry(paths: LogPaths) -> dict:
    s = read_summary(paths.summary) or {}
    return _entry(
        {
            "input": str(paths.input),
            "output": str(paths.output),
            "summary": str(paths.summary),
            "status": "skipped",
            "exit_code": (s.get("posefix_ray") or {}).get("exit_code"),
            "summary_data": s,
            "attempts": [],
        }
    )


def run_batch(
    inputs: Sequence[str],
    out_dir: str,
    posefix: str,
    address: Optional[str] = None,
    force: bool = False,
    max_retries: int = 3,
    cpus_per_task: int = 1,
    spread: bool = True,
    extra_args: Sequence[str] = (),
    timeout_s: Optional[float] = None,
    recursive: bool = False,
    report_path: Optional[str] = None,
    progress=None,
) -> dict:
    """Process ``inputs`` on the Ray cluster at ``address`` and return (and write) the report."""
    import ray

    started = time.time()
    t0 = time.monotonic()
    out = Path(os.path.abspath(out_dir))
    logs = find_inputs(inputs, recursive=recursive, out_dir=out)
    if not logs:
        raise UsageError("no input logs")
    check_names(logs, out)
    out.mkdir(parents=True, exist_ok=True)
    run_id = uuid.uuid4().hex[:12]
    say = progress or (lambda msg: None)

    # the binary as the workers see it, if it runs here too; else the tasks check the outputs
    local_posefix = shutil.which(posefix)
    entries: Dict[str, dict] = {}
    todo: List[LogPaths] = []
    redo_reasons: Counter = Counter()
    for p in logs:
        paths = LogPaths.of(p, out)
        reason = why_incomplete(paths, local_posefix)
        if reason is None and not force:
            entries[str(p)] = _skipped_entry(paths)
        else:
            if reason is not None and (paths.summary.exists() or paths.output.exists()):
                redo_reasons[reason.split(":", 1)[-1].strip()] += 1
            # a fresh staging folder per log and run: stale attempts of an interrupted run
            # (their markers and half-written files) go, so the retry count is this run's
            shutil.rmtree(paths.staging, ignore_errors=True)
            todo.append(paths)
    say(f"{len(logs)} logs: {len(entries)} already complete (skipped), {len(todo)} to process")

    if not ray.is_initialized():
        try:
            ray.init(address=address, logging_level="WARNING", log_to_driver=False)
        except Exception as e:  # ConnectionError, auth errors, timeouts: all end the run
            raise ClusterError(f"cannot connect to the Ray cluster at {address or 'auto'}: {e}")
    cluster = {
        "nodes": sum(1 for n in ray.nodes() if n.get("Alive")),
        "cpus": ray.cluster_resources().get("CPU", 0),
    }
    given = any(a == "--threads" or a.startswith("--threads=") for a in extra_args)
    threads = [] if given else ["--threads", str(int(cpus_per_task))]
    remote = _make_remote(max_retries, cpus_per_task, spread)
    pending = {
        remote.remote(
            str(paths.input), str(out), posefix, run_id, force, [*threads, *extra_args], timeout_s
        ): paths
        for paths in todo
    }
    t_submit = time.monotonic()
    while pending:
        refs = list(pending)
        ready, _ = ray.wait(refs, num_returns=min(len(refs), 64), timeout=1.0)
        for ref in ready:
            paths = pending.pop(ref)
            try:
                result = ray.get(ref)
            except Exception as exc:  # the task's worker died more often than max_retries
                result = _failure_from_exception(paths, exc, max_retries)
            entry = _entry(result)
            entries[str(paths.input)] = entry
            say(
                f"[{len(todo) - len(pending)}/{len(todo)}] {paths.input.name}: {entry['status']}"
                + (f" ({entry['reason']})" if entry.get("reason") else "")
            )
    t_done = time.monotonic()

    # every task is resolved: the staging folders hold only leftovers of dead attempts
    for paths in todo:
        shutil.rmtree(paths.staging, ignore_errors=True)
    try:
        (out / STAGING_DIR).rmdir()
    except OSError:
        pass

    report = build_report(
        [entries[str(p)] for p in logs],
        run_id=run_id,
        started=started,
        wall_s=t_done - t0,
        tasks_s=t_done - t_submit,
        posefix=posefix,
        out_dir=str(out),
        cluster=cluster,
        redo_reasons=dict(redo_reasons),
        force=force,
    )
    if report_path is None:
        report_path = str(out / "posefix-ray-report.json")
    write_json_atomically(Path(report_path), report)
    report["report_path"] = report_path
    return report


def build_report(entries, *, run_id, started, wall_s, tasks_s, posefix, out_dir, cluster,
                 redo_reasons, force) -> dict:
    statuses = Counter(e["status"] for e in entries)
    ran = [e for e in entries if e["status"] == "done"]
    errors = Counter(e["reason"] for e in entries if e["status"] == "failed")
    skipped_scans: Counter = Counter()
    for e in ran:
        skipped_scans.update(e.get("skipped_scans") or {})
    scans_done = sum(e.get("scans") or 0 for e in ran)
    busy_s = sum(e.get("posefix_s") or 0 for e in ran)
    cpus = cluster.get("cpus") or 0
    retries = sum(max(0, e["attempts"] - 1) for e in entries if e["status"] != "skipped")
    return {
        "report_version": REPORT_VERSION,
        "run_id": run_id,
        "started_unix": started,
        "out_dir": out_dir,
        "posefix": posefix,
        "force": force,
        "cluster": cluster,
        "logs": {
            "total": len(entries),
            "done": statuses.get("done", 0),
            "failed": statuses.get("failed", 0),
            "skipped": statuses.get("skipped", 0),
            "done_with_warnings": sum(1 for e in ran if e.get("exit_code") == 3),
        },
        "scans": scans_done,
        "scans_corrected": sum(e.get("scans_corrected") or 0 for e in ran),
        "errors_by_reason": dict(errors),
        "skipped_scans_by_reason": dict(skipped_scans),
        "redone_because": redo_reasons,
        "retries": retries,
        "wall_time_s": round(wall_s, 3),
        "throughput": {
            "logs_per_s": round(len(ran) / tasks_s, 3) if tasks_s > 0 else None,
            "scans_per_s": round(scans_done / tasks_s, 1) if tasks_s > 0 else None,
            "scans_per_s_per_cpu": round(scans_done / tasks_s / cpus, 1)
            if tasks_s > 0 and cpus
            else None,
            "posefix_busy_s": round(busy_s, 3),
            "note": "rates over the task phase (first submit to last result) of the logs "
            "processed in this run; posefix_busy_s: the posefix runs' wall times, added up",
        },
        "entries": entries,
    }


def exit_code(report: dict) -> int:
    """The worst of the logs': 1 if any failed, 3 if any finished with warnings, else 0."""
    if report["logs"]["failed"]:
        return 1
    if report["logs"]["done_with_warnings"]:
        return 3
    return 0
