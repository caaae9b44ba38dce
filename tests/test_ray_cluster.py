"""A real Ray cluster on loopback: a head node and a worker node (two raylets, one CPU each), a sweep
on it through ``--ray-address``, and the worker node's raylet SIGKILLed mid-sweep.

The nodes listen on 127.0.0.2 and 127.0.0.3 (loopback addresses that Ray does not rewrite to the
machine's outward address, as it does 127.0.0.1), and the cluster's token is the test's own. Every
process the test starts is stopped by its session, however the test ends.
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

pytestmark = [pytest.mark.ray, pytest.mark.slow, pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")]

HEAD, WORKER = "127.0.0.2", "127.0.0.3"
GRID = ["--map", "small", "--episodes", "800", "--envs", "8", "--max-steps", "120", "--checkpoint-every", "50"]
GRID += ["--lr", "0.05,0.2", "--seeds", "0-1", "--eval-episodes", "10"]
TRIALS = [f"lr-{lr}/seed-{seed}" for lr in ("0.05", "0.2") for seed in (0, 1)]
FILES = ("metrics.csv", "qtables.npz")  # config.json differs only in its creation time


def _free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def _session_processes(sid: int) -> list[int]:
    """The processes of session ``sid`` (what one ``ray start`` left running)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[3]) == sid and fields[0] != "Z":
                found.append(int(entry.name))
    return found


def _stop(sid: int) -> None:
    for pid in _session_processes(sid):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


class Cluster:
    """``ray start`` of a head node and a worker node, each in a session of its own."""

    def __init__(self, tmp: Path) -> None:
        self.port = _free_port(HEAD)
        self.address = f"{HEAD}:{self.port}"
        # the nodes' logs and sockets: a short path (a socket's path is at most 107 bytes)
        self.temp = Path(tempfile.mkdtemp(prefix="pp-ray-", dir="/tmp"))
        self.env = {
            **os.environ,
            "RAY_USAGE_STATS_ENABLED": "0",
            "RAY_AUTH_MODE": "token",
            "RAY_AUTH_TOKEN": secrets.token_hex(32),
            # a dead node is declared dead within seconds, not the default half minute
            "RAY_health_check_period_ms": "1000",
            "RAY_health_check_failure_threshold": "3",
        }
        self.sessions: list[int] = []

    def start(self, *flags: str) -> None:
        proc = subprocess.Popen(
            [shutil.which("ray") or "ray", "start", "--num-cpus=1", "--disable-usage-stats", *flags],
            env=self.env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        self.sessions.append(proc.pid)
        out, _ = proc.communicate(timeout=180)
        assert proc.returncode == 0, out[-2000:]

    def up(self) -> Cluster:
        self.start("--head", f"--node-ip-address={HEAD}", f"--port={self.port}", "--include-dashboard=false",
                   f"--temp-dir={self.temp}")  # fmt: skip
        self.start(f"--address={self.address}", f"--node-ip-address={WORKER}")
        return self

    def worker_raylet(self) -> int:
        """The pid of the worker node's raylet."""
        for pid in _session_processes(self.sessions[1]):
            try:
                if Path(f"/proc/{pid}/exe").resolve().name == "raylet":
                    return pid
            except OSError:
                continue
        raise AssertionError("the worker node has no raylet")

    def worker_trials(self) -> set[Path]:
        """The run folders of the trial processes running on the worker node now (a trial process is
        a child of a Ray worker there, so it is in that node's session)."""
        folders = set()
        for pid in _session_processes(self.sessions[1]):
            try:
                words = Path(f"/proc/{pid}/cmdline").read_bytes().decode().split("\0")
            except OSError:
                continue
            if "pursuit_physics.learning.sweep" in words:
                folders.add(Path(json.loads(words[words.index("pursuit_physics.learning.sweep") + 1])["folder"]))
        return folders

    def down(self) -> None:
        deadline = time.monotonic() + 30
        while any(_session_processes(sid) for sid in self.sessions) and time.monotonic() < deadline:
            for sid in self.sessions:
                _stop(sid)
            time.sleep(0.2)
        shutil.rmtree(self.temp, ignore_errors=True)


@pytest.fixture
def cluster(tmp_path):
    pytest.importorskip("ray.tune")
    cluster = Cluster(tmp_path)
    try:
        yield cluster.up()
    finally:
        cluster.down()
    assert not any(_session_processes(sid) for sid in cluster.sessions)


def _sweep(out: Path, *flags: str, env: dict | None = None) -> subprocess.Popen:
    command = [sys.executable, "-m", "pursuit_physics.cli", "sweep", "--out", str(out), *GRID, "--parallel", "2"]
    return subprocess.Popen([*command, "--quiet", *flags], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)  # fmt: skip


def _tune_results(out: Path) -> dict[str, dict]:
    """The last result Tune recorded for each trial, by the trial's folder."""
    results = {}
    for path in (out / "ray").glob("*/result.json"):
        lines = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        if lines:
            last = lines[-1]
            results[str(Path(last["config"]["spec"]["folder"]).relative_to(out))] = last
    return results


def test_a_sweep_spreads_over_the_nodes_and_survives_a_dead_worker_node(cluster, tmp_path):
    out = tmp_path / "cluster"
    proc = _sweep(out, "--backend", "ray", "--ray-address", cluster.address, env=cluster.env)
    try:
        # wait for a trial to finish on the worker node and the next to checkpoint there, then kill the node
        finished_there, target = set(), None
        deadline = time.monotonic() + 600
        while target is None:
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"no second trial under way on the worker node: {proc.communicate()[0][-2000:]}")
            for folder in cluster.worker_trials():
                if (folder / "qtables.npz").is_file():
                    finished_there.add(folder)
                elif finished_there and (folder / "checkpoint.npz").is_file():
                    target = folder
            time.sleep(0.05)
        # the whole node dies at once: its raylet, its Ray workers and their trial processes (killing
        # the raylet alone leaves a trial process that may finish its run before it notices)
        cluster.worker_raylet()  # the node is up as a node, with its raylet
        _stop(cluster.sessions[1])
        out_text, _ = proc.communicate(timeout=600)
        assert proc.returncode == 0, out_text[-3000:]
    finally:
        if proc.poll() is None:
            proc.kill()
    # the same sweep on the local backend, once the cluster is done (run beside it, it would take
    # CPU from the nodes and leave one of them a single trial)
    local = tmp_path / "local"
    reference = _sweep(local)
    local_text, _ = reference.communicate(timeout=600)
    assert reference.returncode == 0, local_text[-2000:]
    # every trial's files are those of the local sweep, byte for byte: nothing lost or written twice
    for trial in TRIALS:
        for name in FILES:
            assert (out / trial / name).read_bytes() == (local / trial / name).read_bytes(), (trial, name)
        evals = [json.loads(next((root / trial / "evals").glob("*.json")).read_text()) for root in (out, local)]
        assert evals[0]["results"] == evals[1]["results"]
    assert json.loads((out / "summary.json").read_text()) == json.loads((local / "summary.json").read_text())
    # Tune's records: the trials ran on both nodes, and the one the dead node held resumed on the head
    results = _tune_results(out)
    assert sorted(results) == sorted(TRIALS)
    assert len({r["node_id"] for r in results.values()}) == 2
    interrupted, on_worker = (str(f.relative_to(out)) for f in (target, next(iter(finished_there))))
    assert [trial for trial, r in results.items() if r["resumed"]] == [interrupted]
    assert results[interrupted]["node_id"] != results[on_worker]["node_id"]  # resumed on the head node
