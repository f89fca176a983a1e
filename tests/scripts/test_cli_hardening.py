"""The command lines under misuse: bad options, reused names, Ctrl-C, failing episodes.

Options are checked before the first episode (exit 2, nothing written); a run folder is
never overwritten; Ctrl-C keeps the finished rows; a failing episode is reported by its
configuration and does not lose the others. The process-pool side of
:func:`planners.evaluation.pool.run_jobs` is tested here too (Ray's in test_ray.py).
"""

from __future__ import annotations

import csv
import importlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import needs_extra

from planners.cli import evaluate as cli
from planners.evaluation import episode
from planners.evaluation.episode import EpisodeSpec, run_spec
from planners.evaluation.jobs import JobResults
from planners.evaluation.pool import numba_cache_is_cold, run_jobs
from planners.evaluation.report import PORTABLE_NAME
from planners.evaluation.sweep import MAX_NAME, RunOptions, create_run_dir, run_name

ROOT = Path(__file__).resolve().parents[2]
TINY = ["--policy", "pure-pursuit", "--scenario", "lap", "--v-ref", "8", "--time-limit", "1",
        "--no-figures", "--quiet"]
"""A one-episode sweep of 20 control steps."""


def rows(path: Path) -> list[dict]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


# --- options checked before the first episode -------------------------------------------------


def installed_commands() -> list:
    """(name, main) of every console script of pyproject.toml."""
    import tomllib

    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    commands = []
    for name, target in sorted(scripts.items()):
        module, _, function = target.partition(":")
        main = getattr(importlib.import_module(module), function)
        commands.append(pytest.param(name, main, id=name))
    return commands


@pytest.mark.parametrize("name, main", installed_commands())
def test_a_usage_error_of_every_command_is_one_line_not_the_usage(name, main, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--no-such-option"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{name}: error: ") and err.endswith("(run with --help for usage)\n")
    assert len(err.splitlines()) == 1 and "usage:" not in err


def test_a_bad_value_names_its_option_first(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--seeds", "x"])
    assert capsys.readouterr().err == ("ga-drive-evaluate: error: --seeds: invalid int value: "
                                       "'x' (run with --help for usage)\n")


@pytest.mark.parametrize("argv, message", [
    (["--mu", "0"], "--mu: EnvConfig.mu must be"),
    (["--mu", "0.7", "2.5"], "--mu: EnvConfig.mu must be"),
    (["--time-limit", "0"], "--time-limit must be > 0"),
    (["--seeds", "-1"], "--seeds must be integers in [0, "),
    (["--env", "highway:racetrack-v1", "--seeds", "-1"], "--seeds must be integers in [0, "),
    (["--mu-profile", "900-950=0.3"], "--mu-profile: FrictionProfile: patch "),
    pytest.param(["--policy", "ppo:/missing.zip"],
                 "--policy: policy 'ppo:/missing.zip': policy model file", marks=needs_extra("rl")),
    (["--run-name", ".."], "--run-name must be a portable folder name: letters, digits, "),
    (["--run-name", "a/b"], "--run-name must be a portable folder name: letters, digits, "),
    (["--run-name", "mu=0.3,v=8"], "--run-name must be a portable folder name: letters, "),
    (["--run-name", "x" * 201], "--run-name must be a portable folder name: letters, "),
    (["--overwrite"], "--overwrite needs a run_name, the folder to write into again"),
    (["--workers", "0"], "--workers must be >= 1"),
    (["--threads", "0"], "--threads must be in [1, "),
    (["--ray-address", "127.0.0.1:6379"], "--ray-address only applies to backend 'ray'"),
])
def test_bad_options_exit_2_before_any_episode_and_write_nothing(argv, message, tmp_path,
                                                                 capsys):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        cli.main([*argv, "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"ga-drive-evaluate: error: {message}" in err and "Traceback" not in err
    assert not out.exists()


def test_every_field_a_config_checks_has_its_option():
    """A ConfigError's field is mapped to the option that sets it, for every such field."""
    from dataclasses import fields

    from planners.evaluation.episode import EvalConfig
    from planners.evaluation.highway import HighwayEvalConfig
    from planners.evaluation.sweep import RunOptions

    unchecked = {"record_plans", "extra", "figures", "video", "progress"}
    for cls in (EvalConfig, HighwayEvalConfig, RunOptions):
        assert {f.name for f in fields(cls)} - unchecked <= set(cli.FLAGS), cls.__name__
    options = {s for action in cli.build_parser()._actions for s in action.option_strings}
    assert set(cli.FLAGS.values()) <= options


@pytest.mark.parametrize("policy, module, extra", [("ppo", "stable_baselines3", "rl"),
                                                   ("nmpc", "casadi", "nmpc")])
def test_a_missing_extra_is_one_line_naming_the_install_command(policy, module, extra, tmp_path,
                                                                capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, module, None)  # as if not installed
    with pytest.raises(SystemExit) as exc:
        cli.main(["--policy", policy, "--out", str(tmp_path / "out")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"needs the '{extra}' extra" in err and "pip install" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_train_without_torch_is_one_line_naming_the_install_command(tmp_path, capsys,
                                                                    monkeypatch):
    from planners.cli import train as train_cli

    monkeypatch.setitem(sys.modules, "torch", None)  # as if not installed, with or without SB3
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.raises(SystemExit) as exc:
        train_cli.main(["--timesteps", "10", "--out", str(tmp_path / "t")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ga-drive-train needs the 'rl' extra (torch, stable_baselines3 missing): "
                          "pip install")
    assert len(err.splitlines()) == 1 and not (tmp_path / "t").exists()


def test_train_refuses_repeated_seeds(tmp_path, capsys):
    from planners.cli import train as train_cli

    with pytest.raises(SystemExit) as exc:
        train_cli.main(["--seeds", "0", "0", "--out", str(tmp_path / "t")])
    assert exc.value.code == 2 and "--seeds must be distinct" in capsys.readouterr().err


# --- run folders -------------------------------------------------------------------------------


def test_the_same_run_name_twice_keeps_both_results(tmp_path, capsys):
    argv = [*TINY, "--out", str(tmp_path), "--run-name", "same"]
    assert cli.main(argv) == 0
    first = (tmp_path / "same" / "metrics.csv").read_text()
    assert cli.main([*argv, "--seeds", "3"]) == 0
    assert "writing to" in capsys.readouterr().err
    assert (tmp_path / "same" / "metrics.csv").read_text() == first  # untouched
    assert [r["seed"] for r in rows(tmp_path / "same-2" / "metrics.csv")] == ["3"]
    assert cli.main([*argv, "--seeds", "4", "--overwrite"]) == 0
    assert [r["seed"] for r in rows(tmp_path / "same" / "metrics.csv")] == ["4"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["same", "same-2"]


def test_a_default_run_folder_name_is_portable(tmp_path):
    policy = "pure-pursuit:lookahead_time=1.6,lateral_accel_max=3"
    argv = [*TINY, "--policy", "pure-pursuit", policy, "--seeds", "0", "1"]
    assert cli.main([*argv, "--out", str(tmp_path)]) == 0
    (run,) = tmp_path.iterdir()
    assert PORTABLE_NAME.fullmatch(run.name), run.name
    assert run.name.startswith("lap_pure-pursuit.pure-pursuit-lookahead_time-1.6-lateral_accel"
                               "_max-3_seed0.1_")


@pytest.mark.parametrize("policies", [
    ["ppo:/home/me/my models/best (1).zip", "mypkg.mod:make"],
    [f"ga-mpc:n_pop={n}" for n in range(100, 160)],  # cut to MAX_NAME
])
def test_a_run_name_is_made_of_portable_characters_only(policies, tmp_path):
    name = run_name(("lap", "traffic"), policies, (0, 1))
    assert PORTABLE_NAME.fullmatch(name) and len(name) <= MAX_NAME
    assert name.startswith("lap.traffic_") and name[-16:-7].startswith("_")  # ..._YYYYmmdd-
    assert create_run_dir(tmp_path, name).name == name
    RunOptions(run_name=name)  # one the options accept


def test_two_runs_in_the_same_second_get_two_folders(tmp_path):
    made = [create_run_dir(tmp_path, "lap_pure-pursuit_seed0_20260101-120000")
            for _ in range(3)]
    assert [p.name for p in made] == ["lap_pure-pursuit_seed0_20260101-120000",
                                      "lap_pure-pursuit_seed0_20260101-120000-2",
                                      "lap_pure-pursuit_seed0_20260101-120000-3"]


def test_workers_are_capped_at_the_episodes_and_the_output_says_so(tmp_path, capsys):
    assert cli.main([*TINY, "--workers", "1000", "--out", str(tmp_path), "--run-name", "w"]) == 0
    err = capsys.readouterr().err
    assert "running 1 episode in this process (--workers 1000 capped at min(episodes, cores) " \
           "= 1), 1 numba thread each" in err
    config = json.loads((tmp_path / "w" / "config.json").read_text())
    provenance = config["extra"].pop("provenance")
    assert config["extra"] == {"backend": "pool", "threads": 1}
    assert {"cpu", "isa_level", "numba_target", "packages"} <= set(provenance)


# --- failures and Ctrl-C -------------------------------------------------------------------------


def failing_on_seed_1(spec: EpisodeSpec, record_plans: bool = True):
    if spec.seed == 1:
        raise RuntimeError("the planner diverged")
    return run_spec(spec, record_plans)


def test_a_failing_episode_is_reported_by_configuration_and_the_others_are_written(
        tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(episode, "run_spec", failing_on_seed_1)
    code = cli.main([*TINY, "--seeds", "0", "1", "2", "--out", str(tmp_path), "--run-name", "f"])
    assert code == 1
    run = tmp_path / "f"
    assert [r["seed"] for r in rows(run / "metrics.csv")] == ["0", "2"]
    assert [m["seed"] for m in json.loads((run / "metrics.json").read_text())] == [0, 2]
    err = capsys.readouterr().err
    label = "pure-pursuit lap v_ref=8 mu=0.7 seed=1 time_limit=1"
    assert "1 of 3 episodes failed" in err and f"  {label}: RuntimeError: the planner " \
                                                 "diverged" in err
    (failure,) = json.loads((run / "failures.json").read_text())
    assert failure["episode"] == label and "failing_on_seed_1" in failure["traceback"]


def test_the_files_the_command_counts_are_the_files_in_the_folder(tmp_path, capsys,
                                                                  monkeypatch):
    monkeypatch.setattr(episode, "run_spec", failing_on_seed_1)
    figures = [a for a in TINY if a != "--no-figures"]
    assert cli.main([*figures, "--seeds", "0", "1", "--out", str(tmp_path), "--run-name",
                     "n"]) == 1
    listed = sorted(p.name for p in (tmp_path / "n").rglob("*") if p.is_file())
    assert {"config.json", "failures.json", "metrics.csv", "metrics.json", "summary.md",
            "compute_time.png"} <= set(listed)
    assert f"wrote {len(listed)} files to {tmp_path / 'n'}\n" in capsys.readouterr().out


def raise_on_odd(x: int) -> int:
    if x % 2:
        raise ValueError(f"odd {x}")
    return 10 * x


@pytest.mark.parametrize("workers", [1, 2])
def test_run_jobs_keeps_the_good_results_and_names_the_failures(workers):
    results = run_jobs(raise_on_odd, [(i,) for i in range(5)], workers,
                       [f"x={i}" for i in range(5)], progress=False)
    assert list(results) == [0, 20, 40] and results.indices == [0, 2, 4]
    assert [str(f) for f in results.failures] == ["x=1: ValueError: odd 1",
                                                  "x=3: ValueError: odd 3"]
    assert "raise_on_odd" in results.failures[0].traceback and not results.interrupted


def test_an_interrupt_keeps_the_finished_results_in_order():
    seen = []

    def stop_after_two(index, result):
        seen.append(index)
        if len(seen) == 2:
            raise KeyboardInterrupt

    results = run_jobs(raise_on_odd, [(i,) for i in (0, 2, 4, 6)], 1, list("abcd"),
                       progress=False, on_result=stop_after_two)
    assert isinstance(results, JobResults) and results.interrupted
    assert list(results) == [0, 20] and results.failures == []


def _live_in_group(pgid: int) -> list[int]:
    live = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":  # zombies are dead already
                live.append(int(entry))
    return live


@pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")
def test_ctrl_c_in_a_two_worker_sweep_stops_it_and_keeps_the_finished_rows(tmp_path):
    run = tmp_path / "sigint"
    # 400 one-minute laps take ~200x longer than the first one, so the Ctrl-C sent after the
    # first row lands mid-sweep (8 six-second episodes once finished before it did)
    n_seeds = 400
    argv = [sys.executable, "-m", "planners.cli.evaluate", "--policy", "pure-pursuit",
            "--scenario", "lap", "--v-ref", "8", "--seeds", *map(str, range(n_seeds)),
            "--time-limit", "60", "--workers", "2", "--out", str(tmp_path), "--run-name",
            "sigint", "--no-figures", "--quiet"]
    # its own process group, as a terminal's Ctrl-C reaches the command and its workers
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            if (run / "metrics.csv").exists() and rows(run / "metrics.csv"):
                break
            time.sleep(0.1)
        assert proc.poll() is None, proc.communicate()
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)  # a hang guard, not a speed claim
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    kept = rows(run / "metrics.csv")
    assert 1 <= len(kept) < n_seeds
    assert f"interrupted: {len(kept)} of {n_seeds} episodes finished" in err
    assert [r["seed"] for r in kept] == sorted((r["seed"] for r in kept), key=int)
    assert len(json.loads((run / "metrics.json").read_text())) == len(kept)
    deadline = time.monotonic() + 30  # the kernel reaps the workers' zombies
    while _live_in_group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _live_in_group(proc.pid) == []


# --- threads and the numba cache ---------------------------------------------------------------


def test_a_kernel_without_a_cache_index_is_cold_until_compiled(tmp_path, monkeypatch):
    (tmp_path / "fresh_kernel.py").write_text(
        "from numba import njit\n\n\n@njit(cache=True)\ndef twice(x):\n    return 2.0 * x\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    module = importlib.import_module("fresh_kernel")
    if not hasattr(module.twice, "_cache"):
        pytest.skip("NUMBA_DISABLE_JIT: no kernels to compile")
    assert numba_cache_is_cold([module.twice])
    assert module.twice(1.5) == 3.0
    assert not numba_cache_is_cold([module.twice])
    assert not numba_cache_is_cold([lambda x: x])  # plain functions are never cold


# --- training studies ----------------------------------------------------------------------------


def test_a_run_trained_on_another_machine_lands_its_files_here(tmp_path, monkeypatch):
    import socket

    from planners.training import runs
    from planners.training.train import TrainConfig, TrainResult

    def fake_train(cfg, progress=False):
        out = Path(cfg.out)
        (out / "monitor").mkdir(parents=True)
        (out / "best_model.zip").write_bytes(b"best")
        (out / "final_model.zip").write_bytes(b"final")
        (out / "monitor" / "train.monitor.csv").write_text("r,l,t\n")
        return TrainResult(out, out / "best_model.zip", out / "final_model.zip", 64, 2.0, 32.0)

    monkeypatch.setattr(runs, "train", fake_train)
    out = tmp_path / "seed3"
    result, files = runs._train_task(TrainConfig(seed=3, out=str(out)), "another-machine")
    assert sorted(files) == ["best_model.zip", "final_model.zip", "monitor/train.monitor.csv"]
    assert not out.exists()  # trained in a temporary folder there
    landed = runs._landed(result, files, out)
    assert (landed.out, landed.best_model) == (out, out / "best_model.zip")
    assert landed.final_model.read_bytes() == b"final"
    assert (out / "monitor" / "train.monitor.csv").read_text() == "r,l,t\n"
    here, none = runs._train_task(TrainConfig(seed=4, out=str(tmp_path / "seed4")),
                                   socket.gethostname())
    assert none is None and here.best_model.read_bytes() == b"best"  # written in place
