"""The Ray backend: the same metrics as the process pool, clusters, failures, Ctrl-C.

Every Ray here binds to the loopback interface only (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``
makes Ray take 127.0.0.1 as the node's address; it must be set before ray is imported), uses
at most 2 CPUs and no dashboard, and is stopped by a fixture finalizer.
"""

from __future__ import annotations

import csv
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import skip_without

os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
skip_without("ray")

import ray  # noqa: E402

from planners.cli import evaluate as cli  # noqa: E402
from planners.evaluation.episode import EpisodeSpec, run_spec  # noqa: E402
from planners.evaluation.metrics import TIMING_COLUMNS  # noqa: E402
from planners.evaluation.pool import run_jobs  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
RAY = str(next((p for p in [Path(sys.executable).parent / "ray"] if p.exists()), "ray"))
"""The ``ray`` command of this interpreter's environment."""
TIMING = set(TIMING_COLUMNS)
"""Columns that depend on the machine's load, not on the episode."""


def metric_rows(path: Path) -> list[dict]:
    with path.open() as fh:
        return [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(fh)]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def no_ray_running():
    """No Ray in this process before or after the test (the command starts its own)."""
    if ray.is_initialized():
        ray.shutdown()
    yield
    if ray.is_initialized():
        ray.shutdown()


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray with 2 CPUs for the tests of this module that run jobs directly."""
    if ray.is_initialized():
        ray.shutdown()
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_a_sweep_on_ray_writes_the_same_metrics_as_the_pool(tmp_path, no_ray_running, capsys):
    sweep = ["--policy", "pure-pursuit", "ga-mpc", "--scenario", "lap", "parked", "--v-ref", "8",
             "--seeds", "0", "1", "2", "--time-limit", "1.5", "--workers", "2", "--out",
             str(tmp_path), "--no-figures", "--quiet"]
    assert cli.main([*sweep, "--run-name", "pool"]) == 0
    assert cli.main([*sweep, "--run-name", "ray", "--backend", "ray"]) == 0
    assert "as Ray tasks on a local Ray (2 CPUs)" in capsys.readouterr().err
    assert not ray.is_initialized()  # the local Ray the command started is stopped
    pool, on_ray = (metric_rows(tmp_path / name / "metrics.csv") for name in ("pool", "ray"))
    assert len(pool) == 12
    assert on_ray == pool


def test_a_failing_configuration_among_good_ones_is_reported_and_the_rest_kept(local_ray):
    good = EpisodeSpec("pure-pursuit", "lap", 8.0, 0.7, 0, time_limit=1.0)
    bad = EpisodeSpec("pure-pursuit", "lap", 8.0, 0.0, 1, time_limit=1.0)  # mu = 0
    specs = [good, bad, EpisodeSpec("pure-pursuit", "parked", 8.0, 0.7, 2, time_limit=1.0)]
    results = run_jobs(run_spec, [(s, False) for s in specs], 2,
                       [f"{s.scenario} mu={s.mu:g} seed={s.seed}" for s in specs],
                       progress=False, backend="ray")
    assert [r.spec.seed for r in results] == [0, 2] and results.indices == [0, 2]
    (failure,) = results.failures
    assert failure.label == "lap mu=0 seed=1"
    assert failure.error.startswith("ValueError: ") and "mu" in failure.error
    assert not results.interrupted


def crash_once(marker: str, value: int) -> int:
    """Kill the worker process the first time (a machine's failure), then succeed."""
    if not os.path.exists(marker):
        Path(marker).touch()
        os._exit(1)
    return value


def test_a_task_whose_worker_died_is_retried(local_ray, tmp_path):
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers lack tests/
    try:
        results = run_jobs(crash_once, [(str(tmp_path / "crashed"), 7)], 1, ["crash"],
                           progress=False, backend="ray")
    finally:
        ray.cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert list(results) == [7] and results.failures == []


def test_an_interrupt_cancels_the_remaining_tasks_and_keeps_the_finished(local_ray):
    specs = [EpisodeSpec("pure-pursuit", "lap", 8.0, 0.7, seed, time_limit=1.0)
             for seed in range(6)]

    def interrupt(index, result):
        raise KeyboardInterrupt

    results = run_jobs(run_spec, [(s, False) for s in specs], 1, [str(s.seed) for s in specs],
                       progress=False, on_result=interrupt, backend="ray")
    assert results.interrupted and [r.spec.seed for r in results] == [0]


@pytest.fixture
def ray_cluster(tmp_path):
    """A cluster started with ``ray start --head`` (2 CPUs, loopback); stopped afterwards."""
    port = free_port()
    log = (tmp_path / "head.log").open("w")
    head = subprocess.Popen(
        [RAY, "start", "--head", f"--port={port}", "--node-ip-address=127.0.0.1",
         "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats",
         f"--ray-client-server-port={free_port()}", "--block"],
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while head.poll() is None and time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                time.sleep(0.2)
        assert head.poll() is None, (tmp_path / "head.log").read_text()
        yield f"127.0.0.1:{port}"
    finally:
        head.send_signal(signal.SIGTERM)  # --block: stops the processes it started
        try:
            head.wait(timeout=45)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
            head.wait()
        log.close()


def test_ray_address_drives_an_existing_cluster(ray_cluster, tmp_path):
    argv = [sys.executable, "-m", "planners.cli.evaluate", "--backend", "ray",
            "--ray-address", ray_cluster, "--policy", "pure-pursuit", "--scenario", "lap",
            "--v-ref", "8", "--seeds", "0", "1", "--time-limit", "1", "--out", str(tmp_path),
            "--run-name", "cluster", "--no-figures", "--quiet"]
    done = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    assert f"as Ray tasks on the Ray cluster at {ray_cluster} (2 CPUs)" in done.stderr
    assert [r["seed"] for r in metric_rows(tmp_path / "cluster" / "metrics.csv")] == ["0", "1"]


def test_a_policy_of_another_package_runs_in_the_ray_tasks(tmp_path):
    """An entry point and a MODULE:FACTORY of a package on PYTHONPATH only reach the tasks."""
    plugins = tmp_path / "plugins"
    plugins.mkdir()
    (plugins / "swerve.py").write_text(
        "import numpy as np\n\n\nclass Swerve:\n    def __init__(self, steer):\n"
        "        self.steer = steer\n\n    def reset(self, *, seed=None):\n        pass\n\n"
        "    def act(self, obs, info):\n        return np.array([self.steer, 0.0])\n\n\n"
        "def make(context, steer=0.0):\n    return Swerve(steer)\n")
    dist_info = plugins / "swerve-0.1.dist-info"
    dist_info.mkdir()
    (dist_info / "METADATA").write_text("Metadata-Version: 2.1\nName: swerve\nVersion: 0.1\n")
    (dist_info / "entry_points.txt").write_text("[ga_drive.policies]\nswerve = swerve:make\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(plugins), str(ROOT)]))
    policies = ["swerve:steer=0.3", "swerve:make:steer=0.3", "swerve"]
    argv = [sys.executable, "-m", "planners.cli.evaluate", "--backend", "ray", "--workers", "2",
            "--policy", *policies, "--scenario", "lap", "--v-ref", "8", "--time-limit", "1",
            "--out", str(tmp_path), "--run-name", "plugin", "--no-figures", "--quiet"]
    done = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert "as Ray tasks on a local Ray" in done.stderr
    rows = metric_rows(tmp_path / "plugin" / "metrics.csv")
    assert [r.pop("policy") for r in rows] == policies
    assert rows[0] == rows[1] != rows[2]  # one factory both ways; steer 0 drives otherwise


def test_an_address_with_no_cluster_is_one_line_and_writes_nothing(tmp_path, no_ray_running,
                                                                   capsys):
    code = cli.main(["--backend", "ray", "--ray-address", f"127.0.0.1:{free_port()}",
                     "--out", str(tmp_path / "out"), "--quiet"])
    assert code == 2
    err = capsys.readouterr().err
    assert "error: no Ray cluster at 127.0.0.1:" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
