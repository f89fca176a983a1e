import csv
import json

import pytest

from scripts import evaluate_policy

SHORT = ["--policy", "pure-pursuit", "--scenario", "parked", "--quiet"]


def test_evaluate_writes_metrics_table_and_figures(tmp_path, capsys):
    code = evaluate_policy.main([*SHORT, "--v-ref", "8", "--out", str(tmp_path),
                                 "--run-name", "smoke"])
    assert code == 0
    run = tmp_path / "smoke"
    rows = json.loads((run / "metrics.json").read_text())
    assert len(rows) == 1 and rows[0]["termination"] == "collision"
    assert rows[0]["min_clearance_per_obstacle_m"]["parked"] < 0
    with (run / "metrics.csv").open() as fh:
        header = next(csv.reader(fh))
    assert header[:6] == ["policy", "scenario", "track", "v_ref", "mu", "seed"]
    assert "real_time_factor" in header
    assert (run / "summary.md").read_text().count("| pure-pursuit | parked |") == 1
    assert list(run.glob("*.png"))
    assert json.loads((run / "config.json").read_text())["policies"] == ["pure-pursuit"]
    assert "| pure-pursuit | parked | 8 |" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["--policy", "teleport"], "policy must be one of"),
    (["--scenario", "moon"], "invalid choice"),
    (["--track", "nowhere.csv"], "track"),
])
def test_bad_arguments_exit_non_zero_with_a_message(argv, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        evaluate_policy.main([*argv, "--out", str(tmp_path)])
    assert exc.value.code != 0
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_unwritable_out_exits_non_zero(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code = evaluate_policy.main([*SHORT, "--v-ref", "8", "--out", str(blocker / "sub")])
    assert code == 2
    assert "cannot write to --out" in capsys.readouterr().err


def test_two_workers_give_the_same_metrics_as_one(tmp_path):
    runs = {}
    for workers in (1, 2):
        name = f"w{workers}"
        assert evaluate_policy.main([
            "--policy", "ga-mpc", "pure-pursuit", "--scenario", "traffic", "--time-limit", "4",
            "--workers", str(workers), "--out", str(tmp_path), "--run-name", name,
            "--no-figures", "--quiet"]) == 0
        runs[workers] = json.loads((tmp_path / name / "metrics.json").read_text())
    timing = {"plan_time_mean_ms", "plan_time_p95_ms", "plan_time_max_ms", "real_time_factor"}
    for a, b in zip(runs[1], runs[2], strict=True):
        assert {k: v for k, v in a.items() if k not in timing} == \
            {k: v for k, v in b.items() if k not in timing}
