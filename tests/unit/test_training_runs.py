"""Training runs that survive Ctrl-C, resume, report their evaluations and draw their curve.

The runs are tiny (2 cars, 64-step rollouts, an evaluation every 256 steps). Ctrl-C is a
real SIGINT raised in this process from inside the training env's step, so Python's signal
machinery and the run's handler do what a terminal's Ctrl-C makes them do.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import signal
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import skip_without

skip_without("rl")

from planners.cli import train as train_cli  # noqa: E402
from planners.rl.model_file import load_policy, read_metadata  # noqa: E402
from planners.training import vec_env  # noqa: E402
from planners.training.train import (  # noqa: E402
    TrainConfig,
    evaluation_schedule,
    evaluation_steps,
    final_step,
    segment_seed,
    train,
)

TINY = ["--timesteps", "512", "--n-envs", "2", "--n-steps", "64", "--batch-size", "64",
        "--eval-freq", "256"]
"""A run of 512 steps (8 rollouts of 2 x 64 steps), evaluated at steps 256 and 512."""
STOP_CALL = 200
"""Ctrl-C arrives during the training env's 200th step, i.e. at env step 400."""


@contextlib.contextmanager
def interrupt_at(call: int, how):
    """``how()`` during the ``call``-th step of the 2-car training env (not the eval env)."""
    calls = {"n": 0}
    step_wait = vec_env.Sb3BatchedEnv.step_wait

    def counting(self):
        if self.num_envs == 2:
            calls["n"] += 1
            if calls["n"] == call:
                how()
        return step_wait(self)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(vec_env.Sb3BatchedEnv, "step_wait", counting)
        yield


def ctrl_c() -> None:
    signal.raise_signal(signal.SIGINT)


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory) -> tuple[Path, int, str]:
    """(run folder, exit code, stderr) of a CLI run Ctrl-C'd at step 400, with the bar."""
    out = tmp_path_factory.mktemp("train") / "run"
    err = io.StringIO()
    with interrupt_at(STOP_CALL, ctrl_c), contextlib.redirect_stderr(err):
        code = train_cli.main([*TINY, "--out", str(out)])
    return out, code, err.getvalue()


def test_ctrl_c_exits_130_with_the_message_on_its_own_line_after_the_bar(interrupted):
    out, code, err = interrupted
    assert code == 130
    lines = err.splitlines()
    assert lines[0] == train_cli.torch_build_report()[0]  # the torch build, once
    assert sum(line.startswith("torch ") for line in lines) == 1
    assert "2 evaluations every 256 steps until step 512 (at 256, 512)" in lines[1]
    message = [line for line in lines if "interrupted at step" in line]
    assert message == [f"interrupted at step 400 of 512: checkpoint {out / 'checkpoint'}"
                       f"/model.zip, {out / 'training.json'}; continue with ga-drive-train "
                       f"--resume {out}"]
    before = err.split(message[0])[0]  # the closed bar's last state, then a new line
    assert before.endswith("\n") and "| 400/512 [" in before.split("\n")[-2].split("\r")[-1]
    evaluations = [line for line in err.replace("\r", "\n").splitlines()
                   if line.startswith("evaluation at step")]
    assert len(evaluations) == 1 and evaluations[0].startswith(
        "evaluation at step 256: mean return ")
    assert "of lap, parked, traffic at 8 m/s, " in evaluations[0]
    assert "Traceback" not in err


def test_an_interrupted_run_leaves_a_loadable_checkpoint_and_its_record(interrupted):
    out, _, _ = interrupted
    record = json.loads((out / "training.json").read_text())
    assert (record["status"], record["timesteps"], record["target_timesteps"]) == \
        ("interrupted", 400, 512)
    assert record["checkpoint"] == "checkpoint/model.zip" and record["evaluations"] == 1
    policy, meta = load_policy(out / "checkpoint" / "model.zip")  # the safe loader
    assert meta.training["timesteps"] == 400 and meta.training["config"]["n_envs"] == 2
    action, _ = policy.predict(np.zeros((1, meta.observation_size()), np.float32),
                               deterministic=True)
    assert action.shape == (1, 2)
    stats = json.loads((out / "checkpoint" / "vecnormalize.json").read_text())["ret_rms"]
    assert stats["count"] > 1 and stats["var"] > 0
    with zipfile.ZipFile(out / "checkpoint" / "model.zip") as archive:
        assert "policy.optimizer.pth" in archive.namelist()
    assert not (out / "final_model.zip").exists()  # not a finished run
    assert read_metadata(out / "best_model.zip").training["timesteps"] == 256


def resumed(interrupted_run: Path, folder: Path, *argv: str) -> Path:
    shutil.copytree(interrupted_run, folder)
    assert train_cli.main(["--resume", str(folder), "--quiet", *argv]) == 0
    return folder


def policy_tensors(model: Path) -> dict:
    import torch

    with zipfile.ZipFile(model) as archive:
        return torch.load(io.BytesIO(archive.read("policy.pth")), weights_only=True)


def test_resume_continues_to_the_target_on_the_same_evaluation_steps(interrupted, tmp_path):
    out = resumed(interrupted[0], tmp_path / "a")
    record = json.loads((out / "training.json").read_text())
    assert record["status"] == "finished"
    assert record["timesteps"] == final_step(TrainConfig(total_timesteps=512, n_envs=2,
                                                         n_steps=64), 400) == 528
    assert record["segments"] == [{"from_step": 0, "seed": 0},
                                  {"from_step": 400, "seed": segment_seed(0, 400)}]
    evaluations = np.load(out / "evaluations.npz")
    assert evaluations["timesteps"].tolist() == [256, 512]  # the first one kept
    assert read_metadata(out / "final_model.zip").training["timesteps"] == 528
    assert sorted(p.name for p in (out / "monitor").iterdir()) == [
        "train-from400.monitor.csv", "train.monitor.csv"]
    # resuming the same checkpoint again trains the same model: a resumed run is
    # deterministic (not bit-identical to the uninterrupted run, see planners.training.train)
    again = resumed(interrupted[0], tmp_path / "b")
    first, second = policy_tensors(out / "final_model.zip"), \
        policy_tensors(again / "final_model.zip")
    assert first.keys() == second.keys()
    assert all(np.array_equal(first[k].numpy(), second[k].numpy()) for k in first)
    before = policy_tensors(interrupted[0] / "checkpoint" / "model.zip")
    assert not all(np.array_equal(before[k].numpy(), first[k].numpy()) for k in first)


@pytest.mark.parametrize("argv, message", [
    (["--n-envs", "4"], "--n-envs 4 differs from the run's 2 (--resume keeps the run's config"),
    (["--seed", "3"], "--seed 3 differs from the run's 0"),
    (["--out", "elsewhere"], "--resume continues the run in its own folder: --out does not"),
    (["--seeds", "0", "1"], "--resume continues the run in its own folder: --seeds does not"),
    (["--timesteps", "400"], "is at step 400 of its 400; pass --timesteps above 400"),
])
def test_resume_refuses_options_that_contradict_the_run(interrupted, argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        train_cli.main(["--resume", str(interrupted[0]), *argv])
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_resume_names_what_is_missing(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        train_cli.main(["--resume", str(tmp_path)])
    assert exc.value.code == 2
    assert f"--resume: {tmp_path / 'training.json'} does not exist" in capsys.readouterr().err
    record = {"status": "interrupted", "timesteps": 10, "checkpoint": "checkpoint/model.zip",
              "config": {"algorithm": "sac"}}
    (tmp_path / "training.json").write_text(json.dumps(record))
    with pytest.raises(SystemExit):
        train_cli.main(["--resume", str(tmp_path)])
    assert "--resume continues PPO runs only" in capsys.readouterr().err
    (tmp_path / "training.json").write_text(json.dumps({**record, "config": {"n_envs": 0}}))
    with pytest.raises(SystemExit):
        train_cli.main(["--resume", str(tmp_path)])
    assert "its config is not a valid TrainConfig (TrainConfig.n_envs must be" in \
        capsys.readouterr().err
    (tmp_path / "training.json").write_text(json.dumps({**record, "config": {}}))
    with pytest.raises(SystemExit):
        train_cli.main(["--resume", str(tmp_path)])
    assert "has no checkpoint to resume from" in capsys.readouterr().err


def test_every_option_is_a_config_field_or_says_how_it_meets_resume():
    fields = set(TrainConfig.__dataclass_fields__)
    assert set(train_cli.OPTION_FIELDS.values()) <= fields
    dests = {a.dest for a in train_cli.build_parser()._actions} - {"help", "resume", "quiet"}
    assert dests == set(train_cli.OPTION_FIELDS) | set(train_cli.NOT_WITH_RESUME)


def test_a_second_ctrl_c_stops_at_once_and_still_writes_the_checkpoint(tmp_path):
    def keyboard_interrupt():  # what the run's handler raises on a second Ctrl-C
        raise KeyboardInterrupt

    cfg = TrainConfig(total_timesteps=512, n_envs=2, n_steps=64, batch_size=64,
                      eval_freq=256, out=str(tmp_path / "run"))
    with interrupt_at(50, keyboard_interrupt):
        result = train(cfg, progress=False)
    assert result.interrupted and result.timesteps == 98  # the 50th step never ran
    assert result.final_model == result.best_model == tmp_path / "run/checkpoint/model.zip"
    record = json.loads((tmp_path / "run" / "training.json").read_text())
    assert (record["status"], record["timesteps"], record["evaluations"]) == \
        ("interrupted", 98, 0)
    assert read_metadata(result.final_model).training["timesteps"] == 98


# --- the learning curve ------------------------------------------------------------------------


def test_the_learning_curve_has_one_axis_of_the_runs_env_steps(interrupted, tmp_path):
    from planners.training.progress import learning_curve_figure

    fig = learning_curve_figure(interrupted[0])
    (ax,) = fig.axes  # no twin axis
    assert ax.get_xlim() == (0.0, 400.0)  # a 400-step run, not 190 000-210 000
    assert ax.get_xlabel() == "environment steps (all cars)"
    assert ax.get_ylabel() == "episode return (shaped reward, not normalised)"
    labels = ax.get_legend_handles_labels()[1]
    assert labels[1] == "deterministic evaluation, mean of lap, parked, traffic at 8 m/s"
    assert labels[0].startswith("training episodes (random starts, v_ref 4-12 m/s)")
    # the legend follows the run's config
    run = tmp_path / "run"
    shutil.copytree(interrupted[0], run)
    record = json.loads((run / "training.json").read_text())
    record["config"].update(eval_scenarios=["parked"], eval_v_ref=6.0)
    (run / "training.json").write_text(json.dumps(record))
    labels = learning_curve_figure(run).axes[0].get_legend_handles_labels()[1]
    assert labels[1] == "deterministic evaluation, mean of parked at 6 m/s"


def test_monitor_rows_past_a_resumed_checkpoint_are_left_out(tmp_path):
    from planners.training.progress import read_monitor

    header = '#{"t_start": 0.0, "env_id": null}\nr,l,t,termination,env_steps\n'
    (tmp_path / "train.monitor.csv").write_text(
        header + "1.0,5,0.1,off_road,10\n2.0,5,0.2,off_road,20\n3.0,5,0.3,off_road,30\n")
    (tmp_path / "train-from20.monitor.csv").write_text(
        header + "4.0,5,0.1,off_road,24\n5.0,5,0.2,off_road,40\n")
    steps, returns = read_monitor(tmp_path)
    assert steps.tolist() == [10, 20, 24, 40] and returns.tolist() == [1.0, 2.0, 4.0, 5.0]


# --- what the command prints at start ----------------------------------------------------------


def test_a_run_too_short_for_a_learning_curve_says_so():
    cfg = TrainConfig(total_timesteps=300_000)  # 37 rollouts of 32 x 256 steps
    assert final_step(cfg) == 303_104 and evaluation_steps(cfg) == [200_000]
    assert evaluation_schedule(cfg) == (
        "this run of 303104 steps to step 303104 gets only 1 evaluation (at step 200000), "
        "every 200000 steps; a lower --eval-freq gives a learning curve")
    assert evaluation_schedule(TrainConfig(total_timesteps=100_000)).startswith(
        "this run of 106496 steps to step 106496 gets no evaluation (the best model is the "
        "final one)")
    assert evaluation_schedule(TrainConfig()) == (
        "30 evaluations every 200000 steps until step 6004736 (at 200000, 400000, 600000, "
        "800000, ...)")
    resumed_cfg = TrainConfig(total_timesteps=512, n_envs=2, n_steps=64, eval_freq=255)
    assert evaluation_steps(resumed_cfg, 400) == [508]  # every 127 car steps of 2 cars


@pytest.mark.parametrize("version, cuda, gpu, lines", [
    ("2.13.0+cpu", None, False, ["torch 2.13.0+cpu (CPU build)"]),
    ("2.13.0+cu126", "12.6", True, ["torch 2.13.0+cu126 (CUDA 12.6 build)"]),
    ("2.13.0+cu126", "12.6", False, [
        "torch 2.13.0+cu126 (CUDA 12.6 build)",
        "warning: this CUDA build of torch finds no GPU; training runs on the CPU either way, "
        "and the CPU build is a far smaller install: pip install torch --index-url "
        "https://download.pytorch.org/whl/cpu"]),
])
def test_the_torch_build_line(version, cuda, gpu, lines):
    assert train_cli.torch_build_lines(version, cuda, gpu) == lines


def test_the_torch_build_report_reads_the_installed_torch(monkeypatch):
    import torch

    monkeypatch.setattr(torch, "__version__", "2.13.0+cu126")
    monkeypatch.setattr(torch.version, "cuda", "12.6")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    report = train_cli.torch_build_report()
    assert report[0] == "torch 2.13.0+cu126 (CUDA 12.6 build)"
    assert report[1].endswith("pip install torch --index-url "
                              "https://download.pytorch.org/whl/cpu")
