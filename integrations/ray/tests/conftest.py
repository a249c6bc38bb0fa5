"""Fixtures: the posefix binary, a folder of test logs, and a real two-node Ray cluster.

The cluster is a head and a second node started with ``ray start`` as separate processes, each
in its own process group, on loopback addresses (127.0.0.2 and 127.0.0.3, so each node has its
own IP). They are stopped by killing exactly those process groups and the workers their raylets
started, never by name, so a Ray that someone else runs on the machine is left alone.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
PACKAGE_ROOT = Path(__file__).resolve().parents[1]
N_LOGS = int(os.environ.get("POSEFIX_RAY_TEST_LOGS", "60"))
SIM_SCANS = 200
HEAD_IP, NODE2_IP = "127.0.0.2", "127.0.0.3"
OBJECT_STORE_BYTES = 80 * 1024 * 1024


def _find_posefix() -> Path | None:
    env = os.environ.get("POSEFIX_BIN")
    if env:
        return Path(env)
    for profile in ("release", "debug"):
        p = REPO / "target" / profile / "posefix"
        if p.exists():
            return p
    return None


@pytest.fixture(scope="session")
def posefix_bin() -> Path:
    p = _find_posefix()
    if p is None or not p.exists():
        pytest.skip("no posefix binary: build it (cargo build --release) or set POSEFIX_BIN")
    return p.resolve()


def has_simulate(posefix: Path) -> bool:
    proc = subprocess.run([str(posefix), "simulate", "--help"], capture_output=True, text=True)
    return proc.returncode == 0 and "--seed" in proc.stdout and "--scans" in proc.stdout


def make_logs(posefix: Path, folder: Path, n: int) -> str:
    """``n`` small logs in ``folder``: simulated with different seeds when posefix can, else
    copies of the LEGO log. Returns how they were made."""
    folder.mkdir(parents=True, exist_ok=True)
    if has_simulate(posefix):
        for i in range(n):
            proc = subprocess.run(
                [str(posefix), "simulate", "-o", str(folder / f"log{i:03d}.mcap"),
                 "--scans", str(SIM_SCANS), "--seed", str(i + 1)],
                capture_output=True, text=True,
            )
            if proc.returncode not in (0, 3):
                raise RuntimeError(f"posefix simulate exited {proc.returncode}: {proc.stderr}")
        return f"posefix simulate, {SIM_SCANS} scans, seeds 1..{n}"
    lego = Path(os.environ.get("POSEFIX_SHARED_DIR", REPO.parent / "shared")) / "lego"
    if not lego.is_dir():
        pytest.skip(f"posefix has no `simulate` and {lego} is missing: no test logs")
    first = folder / "log000.mcap"
    subprocess.run([str(posefix), "import", "lego", str(lego), "-o", str(first)],
                   check=True, capture_output=True)
    for i in range(1, n):
        shutil.copyfile(first, folder / f"log{i:03d}.mcap")
    return f"copies of the LEGO log ({lego})"


@pytest.fixture(scope="session")
def logs(posefix_bin, tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("logs")
    how = make_logs(posefix_bin, folder, N_LOGS)
    print(f"\n{N_LOGS} test logs: {how}", file=sys.stderr)
    return folder


# ---------------------------------------------------------------- processes, by id only


def _proc_table() -> dict:
    """pid -> (ppid, pgid) for every process, from /proc."""
    table = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", "rb") as f:
                stat = f.read().decode("utf-8", "replace")
        except OSError:
            continue
        rest = stat[stat.rfind(")") + 2 :].split()
        # fields after the name: state ppid pgrp ...
        if rest[0] == "Z":
            continue
        table[int(entry)] = (int(rest[1]), int(rest[2]))
    return table


def group_and_descendants(pgid: int) -> set:
    """The processes of group ``pgid`` and all their descendants (Ray workers start their own
    sessions, but are children of their raylet)."""
    table = _proc_table()
    found = {pid for pid, (_, pg) in table.items() if pg == pgid}
    grew = True
    while grew:
        more = {pid for pid, (ppid, _) in table.items() if ppid in found and pid not in found}
        found |= more
        grew = bool(more)
    return found


def kill_all(pids: set) -> None:
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def _free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


class RayCluster:
    def __init__(self, root: Path):
        self.root = root
        self.port = _free_port(HEAD_IP)
        self.address = f"{HEAD_IP}:{self.port}"
        token = root / "auth_token"
        token.write_text(secrets.token_hex(32))
        token.chmod(0o600)
        self.env = dict(os.environ)
        self.env.update(
            RAY_AUTH_TOKEN_PATH=str(token),
            RAY_USAGE_STATS_ENABLED="0",
            PYTHONPATH=os.pathsep.join(
                [str(PACKAGE_ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]
            ),
        )
        self.env.pop("RAY_ADDRESS", None)
        self.groups = {}
        self.node_ids = {}
        self.ray = str(Path(sys.executable).with_name("ray"))

    def _start(self, name: str, args: list) -> None:
        log = open(self.root / f"{name}.log", "ab")
        proc = subprocess.Popen(
            [self.ray, "start", "--num-cpus=1", f"--object-store-memory={OBJECT_STORE_BYTES}",
             "--disable-usage-stats", *args],
            env=self.env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True,  # its daemons stay in this group: killpg is exactly them
        )
        rc = proc.wait(timeout=120)
        self.groups[name] = proc.pid  # before the check: a half-started node is stopped too
        if rc != 0:
            log_text = (self.root / f"{name}.log").read_text(errors="replace")[-3000:]
            raise RuntimeError(f"ray start {name} exited {rc}:\n{log_text}")
        self.node_ids[name] = self._node_id_of(proc.pid)

    def _node_id_of(self, pgid: int) -> str | None:
        for pid in group_and_descendants(pgid):
            try:
                argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if argv and argv[0].endswith(b"/raylet"):
                for a in argv:
                    if a.startswith(b"--node_id="):
                        return a.split(b"=", 1)[1].decode()
        return None

    def start(self) -> None:
        self._start("head", [
            "--head", f"--node-ip-address={HEAD_IP}", f"--port={self.port}",
            "--include-dashboard=false", f"--temp-dir={self.root / 'ray'}",
            # notice a dead node within a few seconds
            '--system-config={"health_check_period_ms": 1000, "health_check_failure_threshold": 3}',
        ])
        self.start_node2()

    def start_node2(self) -> None:
        self._start("node2", [
            f"--address={self.address}", f"--node-ip-address={NODE2_IP}",
            '--resources={"node2": 1}',
        ])
        self.wait_for_nodes(2)

    def wait_for_nodes(self, n: int, timeout: float = 60) -> None:
        script = (
            "import ray,sys; ray.init(address=sys.argv[1], logging_level='ERROR');"
            "print(sum(1 for x in ray.nodes() if x['Alive']))"
        )
        deadline = time.monotonic() + timeout
        while True:
            out = subprocess.run([sys.executable, "-c", script, self.address], env=self.env,
                                 capture_output=True, text=True, timeout=120)
            if out.returncode == 0 and out.stdout.strip().splitlines()[-1:] == [str(n)]:
                return
            if time.monotonic() > deadline:
                raise RuntimeError(f"cluster did not reach {n} alive nodes: {out.stdout}{out.stderr}")
            time.sleep(1)

    def kill(self, name: str) -> int:
        """SIGKILL a node's processes and its workers: what a machine dying looks like."""
        pids = group_and_descendants(self.groups.pop(name))
        kill_all(pids)
        return len(pids)

    def stop(self) -> None:
        for name in list(self.groups):
            self.kill(name)

    def driver(self, *args, **popen) -> subprocess.Popen:
        """``python -m posefix_ray`` against this cluster, as a separate process."""
        return subprocess.Popen(
            [sys.executable, "-m", "posefix_ray", "--address", self.address, *map(str, args)],
            env=self.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen,
        )

    def run_driver(self, *args, timeout: float = 600):
        proc = self.driver(*args)
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
            raise AssertionError(f"driver timed out:\n{err[-4000:]}")
        return proc.returncode, out, err


@pytest.fixture(scope="session")
def cluster():
    # short root: Ray's unix socket paths must fit in 107 bytes
    root = Path(tempfile.mkdtemp(prefix="pfray-", dir="/tmp"))
    c = RayCluster(root)
    try:
        c.start()
        yield c
    finally:
        c.stop()
        shutil.rmtree(root, ignore_errors=True)


def read_report(out_dir: Path) -> dict:
    return json.loads((out_dir / "posefix-ray-report.json").read_text())
