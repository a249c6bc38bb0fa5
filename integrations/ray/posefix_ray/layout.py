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
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

MCAP_MAGIC = b"\x89MCAP0\r\n"
FOOTER_OPCODE = b"\x02"
FOOTER_LEN = 20  # summary_start u64, summary_offset_start u64, summary_crc u32
# The smallest valid MCAP: magic, header record, footer record (1 + 8 + 20 bytes), magic.
MIN_MCAP_BYTES = 2 * len(MCAP_MAGIC) + 9 + 9 + FOOTER_LEN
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


def mcap_is_whole(path: Path) -> Optional[str]:
    """None when ``path`` starts with the MCAP magic and ends with a footer record and the
    magic (what a writer puts last, so a truncated file fails), else why not."""
    try:
        size = path.stat().st_size
        if size < MIN_MCAP_BYTES:
            return f"{path.name}: {size} bytes, shorter than any complete MCAP"
        with open(path, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
            f.seek(size - len(MCAP_MAGIC) - 9 - FOOTER_LEN)
            footer = f.read(9 + FOOTER_LEN)
            tail = f.read(len(MCAP_MAGIC))
    except OSError as e:
        return f"{path.name}: {e.strerror or e}"
    if head != MCAP_MAGIC:
        return f"{path.name}: no MCAP magic at the start"
    if tail != MCAP_MAGIC:
        return f"{path.name}: no MCAP magic at the end (truncated?)"
    if footer[:1] != FOOTER_OPCODE or int.from_bytes(footer[1:9], "little") != FOOTER_LEN:
        return f"{path.name}: no footer record before the closing magic"
    return None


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


def why_incomplete(paths: LogPaths) -> Optional[str]:
    """None when the log's output and summary exist and are complete, else the reason.

    Checked, not assumed from the files' presence: the summary parses, names this output,
    records the output's size and the input's size and modification time as they are now,
    and the output starts and ends with the MCAP magic.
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
    return mcap_is_whole(paths.output)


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
