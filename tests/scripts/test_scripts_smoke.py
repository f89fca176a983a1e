import csv
import json

import pytest

from planners.evaluation.metrics import TIMING_COLUMNS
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


def test_policy_options_reach_the_run_and_name_its_rows(tmp_path):
    policy = "pure-pursuit:lookahead_time=1.6,lateral_accel_max=3"
    assert evaluate_policy.main(["--policy", "pure-pursuit", policy, "--scenario", "parked",
                                 "--v-ref", "8", "--out", str(tmp_path), "--run-name", "opt",
                                 "--quiet"]) == 0
    run = tmp_path / "opt"
    assert json.loads((run / "config.json").read_text())["policies"] == ["pure-pursuit", policy]
    default, tuned = json.loads((run / "metrics.json").read_text())
    assert (default["policy"], tuned["policy"]) == ("pure-pursuit", policy)
    assert tuned["max_abs_y_m"] != default["max_abs_y_m"]  # the options changed the driving
    with (run / "metrics.csv").open() as fh:
        assert [row[0] for row in csv.reader(fh)][1:] == ["pure-pursuit", policy]
    assert f"| {policy} | parked |" in (run / "summary.md").read_text()
    tops = sorted(p.name for p in run.glob("top_parked_*.png"))
    assert tops == ["top_parked_pure-pursuit-lookahead_time-1.6-lateral_accel_max-3_v8_mu0.7"
                    "_seed0.png", "top_parked_pure-pursuit_v8_mu0.7_seed0.png"]


@pytest.mark.parametrize("argv, message", [
    (["--policy", "teleport"], "policy must be one of"),
    (["--policy", "ga-mpc:n_popp=30"], "has no option 'n_popp'; allowed: "),
    (["--policy", "pure-pursuit", "ga-mpc:n_pop=5"], "GAConfig.n_pop must be an integer >= 12"),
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
    assert "error: --out: cannot write to" in capsys.readouterr().err


def test_two_workers_give_the_same_metrics_as_one(tmp_path):
    runs = {}
    for workers in (1, 2):
        name = f"w{workers}"
        assert evaluate_policy.main([
            "--policy", "ga-mpc", "pure-pursuit", "--scenario", "traffic", "--time-limit", "4",
            "--workers", str(workers), "--out", str(tmp_path), "--run-name", name,
            "--no-figures", "--quiet"]) == 0
        runs[workers] = json.loads((tmp_path / name / "metrics.json").read_text())
    timing = set(TIMING_COLUMNS)
    for a, b in zip(runs[1], runs[2], strict=True):
        assert {k: v for k, v in a.items() if k not in timing} == \
            {k: v for k, v in b.items() if k not in timing}


def test_make_results_rebuild_writes_the_documents_from_a_previous_run(tmp_path, capsys):
    from scripts import make_results

    assert evaluate_policy.main(["--policy", "pure-pursuit", "--scenario", "lap", "--v-ref", "8",
                                 "--time-limit", "2", "--out", str(tmp_path), "--run-name", "r",
                                 "--no-figures", "--quiet"]) == 0
    docs = tmp_path / "docs"
    (docs / "results").mkdir(parents=True)
    (docs / "results" / "metrics.json").write_text((tmp_path / "r" / "metrics.json").read_text())
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- results:start -->\nold\n<!-- results:end -->\nrest\n")
    with pytest.raises(SystemExit) as exc:  # no run.json yet
        make_results.main(["--rebuild", "--docs", str(docs), "--readme", str(readme)])
    assert exc.value.code != 0 and "run.json" in capsys.readouterr().err
    run = {"command": "python -m scripts.make_results --seeds 7", "machine": "a test machine"}
    (docs / "results" / "run.json").write_text(json.dumps(run))
    (docs / "discussion.md").write_text("What the run shows.")
    assert make_results.main(["--rebuild", "--docs", str(docs), "--readme", str(readme)]) == 0
    text = (docs / "results.md").read_text()
    assert "Produced by `python -m scripts.make_results --seeds 7` on a test machine." in text
    assert "What the run shows." in text
    assert "| lap | 8 | 0.7 | completes, \\|y\\| < 1.75 m | time limit, max abs y" in text
    assert "| pure-pursuit | lap | 8 | 0.7 | 0 | no | time_limit |" in text
    new_readme = readme.read_text()
    assert new_readme.startswith("intro\n") and new_readme.endswith("rest\n")
    assert "old" not in new_readme and "--seeds 7" in new_readme


def test_make_results_add_replaces_one_policys_rows_and_names_both_commands(tmp_path, capsys):
    from scripts import make_results

    assert evaluate_policy.main(["--policy", "pure-pursuit", "ga-mpc", "--scenario", "lap",
                                 "parked", "--v-ref", "8", "--time-limit", "1", "--out",
                                 str(tmp_path), "--run-name", "r", "--no-figures",
                                 "--quiet"]) == 0
    docs = tmp_path / "docs"
    (docs / "results").mkdir(parents=True)
    (docs / "results" / "metrics.json").write_text((tmp_path / "r" / "metrics.json").read_text())
    run = {"command": "python -m scripts.make_results --seeds 0", "machine": "machine A"}
    (docs / "results" / "run.json").write_text(json.dumps(run))
    readme = tmp_path / "README.md"
    readme.write_text("<!-- results:start -->\nold\n<!-- results:end -->\n")
    base = ["--docs", str(docs), "--readme", str(readme)]
    for bad in (["--add"], ["--scenario", "lap"], ["--add", "--rebuild", "--policy", "ga-mpc"]):
        with pytest.raises(SystemExit) as exc:
            make_results.main([*bad, *base])
        assert exc.value.code == 2
    capsys.readouterr()
    assert make_results.main(["--add", "--policy", "pure-pursuit", "--scenario", "lap",
                              "--v-ref", "8", "--workers", "1", *base]) == 0
    rows = json.loads((docs / "results" / "metrics.json").read_text())
    assert [(r["policy"], r["scenario"], r["termination"]) for r in rows] == [
        ("pure-pursuit", "lap", "lap_complete"), ("ga-mpc", "lap", "time_limit"),
        ("pure-pursuit", "parked", "time_limit"), ("ga-mpc", "parked", "time_limit")]
    figures = docs / "figures" / "pure-pursuit"
    assert (figures / "signals_lap.png").exists()
    # a compute-time figure of the lap alone would stand for both scenarios: not written
    assert not (figures / "compute_time.png").exists()
    text = (docs / "results.md").read_text()
    assert ("Produced by `python -m scripts.make_results --seeds 0` on machine A, then "
            "`python -m scripts.make_results --add --policy pure-pursuit") in text
    assert "(the rows of pure-pursuit)" in text
    assert json.loads((docs / "results" / "run.json").read_text())["additions"][0][
        "policies"] == ["pure-pursuit"]
    assert make_results.main(["--add", "--policy", "pure-pursuit", "--scenario", "lap",
                              "parked", "--v-ref", "8", "--workers", "1", *base]) == 0
    assert (figures / "compute_time.png").exists()  # every pure-pursuit episode re-ran


def test_optimality_gap_retable_writes_the_per_run_table_from_the_csvs(tmp_path, capsys):
    from scripts.optimality_gap import main

    (tmp_path / "states.csv").write_text("state,source\n1,parked\n0,lap\n2,parked\n")
    lines = ["state,planner,budget,rollouts,cost,ratio,wall_time_s"]
    for state, ipopt, ga in ((0, 0.1, 0.11), (1, 0.2, 0.3), (2, 0.4, 0.42)):
        lines += [f"{state},ipopt,-,0,{ipopt},1.0,0.1",
                  f"{state},ga-mpc,50x10,491,{ga},{ga / ipopt},0.01"]
    (tmp_path / "costs.csv").write_text("\n".join(lines) + "\n")
    assert main(["--retable", str(tmp_path)]) == 0
    table = (tmp_path / "table.md").read_text()
    assert "| ga-mpc | 50x10 | 491 | 1.100 | 1.420 |" in table  # ratios 1.1, 1.5, 1.05
    assert "| lap | 1 | 0.1000 | 1.100 (1.100) | - | - | - |" in table
    assert "| parked | 2 | 0.3000 | 1.275 (1.500) | - | - | - |" in table
    assert (tmp_path / "gap.png").stat().st_size > 0
    with pytest.raises(SystemExit):
        main(["--retable", str(tmp_path / "nothing")])


def test_vec_benchmark_rows_cover_every_size_and_the_one_thread_run():
    import numba

    from planners.cli.benchmark import bench_vec, main

    result = bench_vec(40, sizes=(1, 2), repeats=2)  # a smoke test: no timing is asserted
    rows = {(r["num_envs"], r["threads"]): r for r in result["vector"]}
    assert (2, 1) in rows and result["repeats"] == 2
    assert len(rows) == (3 if numba.get_num_threads() > 1 else 2)
    assert all(r["ratio_min"] <= r["ratio"] <= r["ratio_max"] for r in rows.values())
    with pytest.raises(SystemExit) as exc:
        main(["vec", "--repeats", "0"])
    assert exc.value.code == 2
