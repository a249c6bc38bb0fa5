"""Throughput on this machine, for the README: posefix alone on one core, then the driver on the
same two-node local cluster the tests use. Not collected by pytest; run it as

    PYTHONPATH=integrations/ray:integrations/ray/tests POSEFIX_BIN=target/release/posefix \\
        integrations/ray/.venv/bin/python integrations/ray/tests/bench_throughput.py [N_LOGS]
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from conftest import RayCluster, make_logs


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 300
    posefix = Path(os.environ["POSEFIX_BIN"]).resolve()
    root = Path(tempfile.mkdtemp(prefix="pfbench-", dir="/tmp"))
    try:
        logs = root / "logs"
        how = make_logs(posefix, logs, n)
        first = sorted(logs.glob("*.mcap"))[0]
        s_path = root / "one.summary.json"
        k = 20
        t = time.monotonic()
        for _ in range(k):
            subprocess.run([str(posefix), "run", str(first), "-o", str(root / "one.mcap"),
                            "--summary", str(s_path), "-q", "--threads", "1"], check=True)
        alone = (time.monotonic() - t) / k
        scans = json.loads(s_path.read_text())["scans"]
        size = first.stat().st_size
        print(f"logs: {how}; {scans} scans, {size / 1e3:.0f} kB each")
        print(f"posefix alone, 1 thread: {alone * 1e3:.0f} ms per log = {1 / alone:.1f} logs/s, "
              f"{scans / alone:.0f} scans/s")

        cluster = RayCluster(root)
        try:
            cluster.start()
            out = root / "out"
            rc, _, err = cluster.run_driver(logs, "-o", out, "--posefix", posefix, "-q")
            assert rc == 0, err
            r = json.loads((out / "posefix-ray-report.json").read_text())
            t = r["throughput"]
            print(f"ray, 2 nodes x 1 CPU: {n} logs in {r['wall_time_s']} s wall (driver start to "
                  f"end), task phase {t['logs_per_s']} logs/s = {t['scans_per_s']} scans/s, "
                  f"{t['scans_per_s_per_cpu']} scans/s per CPU, "
                  f"{t['logs_per_s'] / r['cluster']['cpus']:.1f} logs/s per CPU")
            rc, _, err = cluster.run_driver(logs, "-o", out, "--posefix", posefix, "-q")
            r2 = json.loads((out / "posefix-ray-report.json").read_text())
            print(f"rerun, all {r2['logs']['skipped']} skipped as complete: {r2['wall_time_s']} s")
        finally:
            cluster.stop()
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
