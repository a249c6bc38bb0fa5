"""``posefix-ray``: the command line of the driver. Only this file maps outcomes to exit codes.

Exit codes, as posefix's: 0 every log done (or skipped as complete), 1 a log failed, 2 usage,
3 every log done but some finished with warnings.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from typing import List, Optional

from .driver import ClusterError, UsageError, exit_code, run_batch


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="posefix-ray",
        description="Correct many logs with posefix on a Ray cluster: one task per log, "
        "inputs and outputs on a filesystem every worker sees.",
        epilog="Options after -- go to every `posefix run`, e.g. -- --method lecture --mode estimate.",
    )
    p.add_argument("inputs", nargs="+", help="log files, folders (their *.mcap) or glob patterns")
    p.add_argument("-o", "--out-dir", required=True, help="folder for NAME.mcap and NAME.summary.json (as posefix run names a batch's outputs)")
    p.add_argument(
        "--posefix",
        default=os.environ.get("POSEFIX_BIN", "posefix"),
        help="the posefix binary as the workers see it [$POSEFIX_BIN, else posefix on PATH]",
    )
    p.add_argument(
        "--address",
        default=os.environ.get("RAY_ADDRESS"),
        help="Ray cluster address, e.g. 10.0.0.5:6379 [$RAY_ADDRESS, else what ray.init() finds]",
    )
    p.add_argument("--force", action="store_true", help="redo logs whose complete results exist")
    p.add_argument("--max-retries", type=int, default=3, help="retries of a task whose worker died [3]")
    p.add_argument("--cpus-per-task", type=int, default=1, help="CPUs per log, also posefix --threads [1]")
    p.add_argument("--no-spread", action="store_true", help="Ray's default scheduling instead of SPREAD")
    p.add_argument("--timeout", type=float, default=None, help="seconds one posefix run may take")
    p.add_argument("-r", "--recursive", action="store_true", help="also *.mcap in sub-folders")
    p.add_argument("--report", default=None, help="report JSON [OUT_DIR/posefix-ray-report.json]")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    return p


def main(argv: Optional[List[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    extra: List[str] = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1 :]
    args = parser().parse_args(argv)
    posefix = args.posefix
    # a relative path or a bare name is resolved here only if it exists here; workers on other
    # machines resolve a bare name on their own PATH
    if os.sep in posefix and os.path.exists(posefix):
        posefix = os.path.abspath(posefix)
    elif os.sep not in posefix and shutil.which(posefix) is None:
        print(f"posefix-ray: note: {posefix} is not on this machine's PATH; "
              "the workers must have it", file=sys.stderr)
    say = None if args.quiet else (lambda msg: print(f"posefix-ray: {msg}", file=sys.stderr))
    try:
        report = run_batch(
            args.inputs,
            args.out_dir,
            posefix,
            address=args.address,
            force=args.force,
            max_retries=args.max_retries,
            cpus_per_task=args.cpus_per_task,
            spread=not args.no_spread,
            extra_args=extra,
            timeout_s=args.timeout,
            recursive=args.recursive,
            report_path=args.report,
            progress=say,
        )
    except UsageError as e:
        print(f"posefix-ray: error: {e}", file=sys.stderr)
        return 2
    except ClusterError as e:
        print(f"posefix-ray: error: {e}", file=sys.stderr)
        return 1
    logs = report["logs"]
    if not args.quiet:
        print(
            f"posefix-ray: {logs['total']} logs: {logs['done']} done "
            f"({logs['done_with_warnings']} with warnings), {logs['failed']} failed, "
            f"{logs['skipped']} skipped; {report['scans_corrected']} scans corrected; "
            f"{report['retries']} retries; {report['wall_time_s']} s; report {report['report_path']}",
            file=sys.stderr,
        )
        for reason, n in sorted(report["errors_by_reason"].items(), key=lambda kv: -kv[1]):
            print(f"posefix-ray:   {n} x {reason}", file=sys.stderr)
    return exit_code(report)


if __name__ == "__main__":
    sys.exit(main())
