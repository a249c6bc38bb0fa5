"""One log on one worker: run the posefix binary on it and commit its results.

``process_log`` is a plain function (the Ray task in ``driver.py`` wraps it) so it can be
tested and reused without a cluster. It never raises for a log's own failure: a posefix
exit 1 or 2 comes back as a ``failed`` result, which Ray does not retry. Only the death of
the worker or its node makes Ray run it again, and a retried attempt starts afresh in its own
staging folder, so a half-done attempt can leave nothing under the final names.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import List, Optional, Sequence

from .layout import (
    LogPaths,
    fsync_dir,
    input_identity,
    output_incomplete,
    read_summary,
    why_incomplete,
    write_json_atomically,
)

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_WARNINGS = 0, 1, 2, 3
STDERR_KEEP = 4000


def _die_with_parent() -> None:
    """In the child, before exec: get SIGKILL when the worker that started us dies (Linux).

    Ray already ends a dead worker's children; this also covers a worker killed with SIGKILL
    on a node whose raylet survives. Elsewhere it does nothing.
    """
    if _PRCTL is not None:
        _PRCTL(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def _load_prctl():
    if not sys.platform.startswith("linux"):
        return None
    try:
        import ctypes

        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


_PRCTL = _load_prctl()


def _node_id() -> Optional[str]:
    try:
        import ray

        if ray.is_initialized():
            return ray.get_runtime_context().get_node_id()
    except Exception:  # outside a Ray worker
        pass
    return None


def error_reason(stderr: str, paths: Sequence[str]) -> str:
    """posefix's error line with the log's own paths taken out, to count errors by reason."""
    lines = [l.strip() for l in stderr.splitlines() if l.strip()]
    line = next((l for l in lines if "error" in l.lower()), lines[0] if lines else "")
    line = re.sub(r"^posefix:\s*(error:\s*)?", "", line)
    for p in sorted(paths, key=len, reverse=True):
        if p:
            line = line.replace(p, "{path}")
    # numbers that vary per log (scan index, log time, byte offsets) make every reason unique
    line = re.sub(r"\d+(\.\d+)?", "N", line)
    return line[:200] or "no message"


def list_attempts(staging: Path) -> List[dict]:
    out = []
    for marker in sorted(staging.glob("attempt-*.json")):
        value = read_summary(marker)
        if value is not None:
            out.append(value)
    return sorted(out, key=lambda a: a.get("started") or 0)


def process_log(
    input_path: str,
    out_dir: str,
    posefix: str,
    run_id: str,
    force: bool = False,
    extra_args: Sequence[str] = (),
    timeout_s: Optional[float] = None,
) -> dict:
    paths = LogPaths.of(Path(input_path), Path(out_dir))
    attempt_id = uuid.uuid4().hex[:12]
    work = paths.staging / attempt_id
    work.mkdir(parents=True, exist_ok=True)
    attempt = {
        "attempt": attempt_id,
        "run_id": run_id,
        "node_id": _node_id(),
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "started": time.time(),
    }
    # the marker outlives the work folder: the driver counts these to report retries
    write_json_atomically(paths.staging / f"attempt-{attempt_id}.json", attempt)
    result = {
        "input": str(paths.input),
        "output": str(paths.output),
        "summary": str(paths.summary),
        "attempt": attempt_id,
        "node_id": attempt["node_id"],
        "host": attempt["host"],
    }
    try:
        # A previous attempt of this same run may have committed and then died before Ray
        # got its result: do not redo it (exactly once per run, even with --force).
        committed = read_summary(paths.summary)
        if why_incomplete(paths, posefix) is None and committed is not None:
            same_run = committed.get("posefix_ray", {}).get("run_id") == run_id
            if same_run or not force:
                result.update(
                    status="done" if same_run else "skipped",
                    exit_code=committed["posefix_ray"].get("exit_code", 0),
                    summary_data=committed,
                    attempts=list_attempts(paths.staging),
                )
                return result
        result.update(_run_and_commit(paths, work, posefix, run_id, attempt, extra_args, timeout_s))
        result["attempts"] = list_attempts(paths.staging)
        return result
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _run_and_commit(paths, work, posefix, run_id, attempt, extra_args, timeout_s) -> dict:
    tmp_out = work / paths.output.name
    tmp_summary = work / "posefix-summary.json"
    cmd = [
        posefix,
        "run",
        str(paths.input),
        "-o",
        str(tmp_out),
        "--summary",
        str(tmp_summary),
        "-q",
        *extra_args,
    ]
    t0 = time.monotonic()
    try:
        proc = subprocess.run(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            timeout=timeout_s,
            preexec_fn=_die_with_parent if _PRCTL is not None else None,
        )
    except FileNotFoundError:
        return {"status": "failed", "exit_code": None, "reason": f"posefix not found: {posefix}"}
    except PermissionError as e:
        return {"status": "failed", "exit_code": None, "reason": f"posefix not runnable: {e}"}
    except subprocess.TimeoutExpired:
        return {"status": "failed", "exit_code": None, "reason": f"timed out after {timeout_s} s"}
    elapsed = time.monotonic() - t0
    stderr = proc.stderr.decode("utf-8", "replace")[-STDERR_KEEP:]
    base = {"exit_code": proc.returncode, "posefix_s": round(elapsed, 6)}
    if proc.returncode not in (EXIT_OK, EXIT_WARNINGS):
        if proc.returncode < 0:
            reason = f"posefix killed by signal {-proc.returncode}"
        else:
            reason = error_reason(stderr, [str(paths.input), str(tmp_out), str(tmp_summary)])
        return {**base, "status": "failed", "reason": reason, "stderr": stderr}

    summary = read_summary(tmp_summary)
    problem = None if summary is not None else "posefix wrote no readable summary"
    problem = problem or output_incomplete(posefix, tmp_out, summary.get("messages_written"))
    if problem:
        return {**base, "status": "failed", "reason": problem, "stderr": stderr}

    summary["input"] = str(paths.input)
    summary["output"] = paths.output.name  # relative: the shared folder may sit elsewhere
    summary["posefix_ray"] = {
        "run_id": run_id,
        "attempt": attempt["attempt"],
        "node_id": attempt["node_id"],
        "host": attempt["host"],
        "exit_code": proc.returncode,
        "output_bytes": tmp_out.stat().st_size,
        **input_identity(paths.input),
        "posefix_s": round(elapsed, 6),
        "committed": time.time(),
    }
    final_summary_tmp = work / paths.summary.name
    write_json_atomically(final_summary_tmp, summary)
    with open(tmp_out, "rb") as f:
        os.fsync(f.fileno())

    # commit: old summary out, output in, new summary in (summary present => output complete)
    try:
        os.unlink(paths.summary)
    except FileNotFoundError:
        pass
    fsync_dir(paths.summary.parent)
    os.replace(tmp_out, paths.output)
    fsync_dir(paths.output.parent)
    os.replace(final_summary_tmp, paths.summary)
    fsync_dir(paths.summary.parent)
    status = "done"
    return {**base, "status": status, "summary_data": summary, "stderr": stderr}


def describe(result: dict) -> str:
    return json.dumps({k: v for k, v in result.items() if k != "summary_data"})
