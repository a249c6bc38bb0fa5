"""Where a log's results live and when they count as complete. No Ray in here.

For an input ``DIR_IN/NAME.mcap`` and an output folder ``OUT``:

* ``OUT/NAME.mcap``            the corrected log (posefix's output), named as ``posefix run``
  names a batch's outputs
* ``OUT/NAME.summary.json``    posefix's summary, plus a ``posefix_ray`` block
* ``OUT/.posefix-ray/NAME/``   staging: one sub-folder per attempt, and one marker file per
  attempt (``attempt-ID.json``) that the driver counts to report retries

Commit order: the output is renamed into place first, the summary last, and a summary that
is replaced is removed before the new output goes in. So at every instant "the summary exists
and names this output with this size" implies "the output is complete".
"""

from __future__ import annotations

import json
import os
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

STAGING_DIR = ".posefix-ray"
OUTPUT_SUFFIX = ".mcap"
SUMMARY_SUFFIX = ".summary.json"


def log_name(input_path: Path) -> str:
    """The name a log's results are filed under: the input's file name without ``.mcap``."""
    name = input_path.name
    return name[: -len(".mcap")] if name.endswith(".mcap") else name


@dataclass(frozen=True)
class LogPaths:
    input: Path
    output: Path
    summary: Path
    staging: Path

    @staticmethod
    def of(input_path: Path, out_dir: Path) -> "LogPaths":
        name = log_name(input_path)
        return LogPaths(
            input=input_path,
            output=out_dir / (name + OUTPUT_SUFFIX),
            summary=out_dir / (name + SUMMARY_SUFFIX),
            staging=out_dir / STAGING_DIR / name,
        )


def output_incomplete(posefix: Optional[str], output: Path, messages) -> Optional[str]:
    """None when ``output`` is a complete posefix output of ``messages`` messages, else why not.

    The definition is posefix's own, the one its batch resume and its own runs use (the MCAP
    magic at both ends, the footer, the summary section's CRC, the Statistics message count):
    ``posefix verify OUTPUT --messages N``, not a second implementation here. Without a binary
    that runs here the output counts as not checked, hence not complete (the driver then leaves
    the check to a task, on a worker that has the binary).
    """
    if not isinstance(messages, int) or isinstance(messages, bool):
        return f"{output.name}: the summary has no messages_written"
    if not posefix:
        return f"{output.name}: not checked (no posefix binary here)"
    try:
        proc = subprocess.run(
            [posefix, "verify", str(output), "--messages", str(messages)],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            timeout=120,
        )
    except (OSError, subprocess.TimeoutExpired) as e:
        return f"{output.name}: not checked (posefix verify: {e})"
    if proc.returncode == 0:
        return None
    lines = [l.strip() for l in proc.stderr.decode("utf-8", "replace").splitlines() if l.strip()]
    line = lines[-1] if lines else f"posefix verify exited {proc.returncode}"
    return re.sub(r"^posefix:\s*(error:\s*)?", "", line)


def input_identity(path: Path) -> dict:
    st = path.stat()
    return {"input_bytes": st.st_size, "input_mtime_ns": st.st_mtime_ns}


def read_summary(path: Path) -> Optional[dict]:
    try:
        with open(path, "rb") as f:
            value = json.load(f)
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def why_incomplete(paths: LogPaths, posefix: Optional[str]) -> Optional[str]:
    """None when the log's output and summary exist and are complete, else the reason.

    Checked, not assumed from the files' presence: the summary parses, names this output,
    records the output's size and the input's size and modification time as they are now,
    and the output is complete by posefix's definition (``output_incomplete``, through the
    binary ``posefix``).
    """
    summary = read_summary(paths.summary)
    if summary is None:
        if paths.summary.exists():
            return f"{paths.summary.name}: not a JSON object"
        return f"{paths.summary.name}: missing"
    named = summary.get("output")
    if not isinstance(named, str) or Path(named).name != paths.output.name:
        return f"{paths.summary.name}: names output {named!r}, not {paths.output.name}"
    meta = summary.get("posefix_ray")
    if not isinstance(meta, dict):
        return f"{paths.summary.name}: no posefix_ray block"
    try:
        size = paths.output.stat().st_size
    except OSError:
        return f"{paths.output.name}: missing"
    if meta.get("output_bytes") != size:
        return (
            f"{paths.output.name}: {size} bytes, the summary says {meta.get('output_bytes')}"
        )
    try:
        now = input_identity(paths.input)
    except OSError:
        now = None
    if now is not None and any(meta.get(k) != v for k, v in now.items()):
        return f"{paths.input.name}: changed since its output was written"
    return output_incomplete(posefix, paths.output, summary.get("messages_written"))


def fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_json_atomically(path: Path, value: dict) -> None:
    """Write ``value`` to a temporary name beside ``path``, fsync, rename into place."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(value, f, indent=2, sort_keys=False)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    fsync_dir(path.parent)
