"""The friction study: stretches, settle times per stretch, its tables and its script."""

import csv
import dataclasses
import math

import numpy as np
import pytest

from ga_drive_env.friction import FrictionPatch, FrictionProfile
from ga_drive_env.state import IX_S, NX
from planners.evaluation.episode import EpisodeResult, EpisodeSpec
from scripts.friction_study import (
    FrictionStudyConfig,
    Stretch,
    adaptive_twin,
    case_table,
    stretch_settle_times,
    stretches,
    study_rows,
)


def test_stretches_split_at_the_patch_ends_and_the_last_runs_to_the_end():
    profile = FrictionProfile(base=0.7, patches=(FrictionPatch(345.0, 380.0, 0.3),
                                                 FrictionPatch(200.0, 235.0, 0.2)))
    assert stretches(profile) == [Stretch(0.0, 200.0, 0.7), Stretch(200.0, 235.0, 0.2),
                                  Stretch(235.0, 345.0, 0.7), Stretch(345.0, 380.0, 0.3),
                                  Stretch(380.0, math.inf, 0.7)]
    assert stretches(FrictionProfile(base=0.4)) == [Stretch(0.0, math.inf, 0.4)]


def _episode(policy, s, mu_hat, loaded, patches=None, termination="lap_complete"):
    """An episode at 1 m per step; the estimate behind each action."""
    n = len(s)
    states = np.zeros((n + 1, NX))
    states[:n, IX_S] = s
    spec = EpisodeSpec(policy, "lap", 8.0, 0.7, 0, friction_patches=patches)
    diagnostics = {} if mu_hat is None else {"mu_hat": np.asarray(mu_hat, float),
                                             "mu_loaded": np.asarray(loaded, float)}
    return EpisodeResult(spec=spec, t=np.arange(n + 1) * 0.05, states=states,
                         inputs=np.zeros((n, 2)), obstacles=np.zeros((n + 1, 0, 7)),
                         clearances=np.zeros((n + 1, 0)), plan_times=np.zeros(n),
                         stage_costs=np.zeros(n), plans=[None] * n, termination=termination,
                         metrics={"lap_time_s": 12.5, "max_abs_y_m": 1.2},
                         diagnostics=diagnostics)


def test_settle_time_is_taken_per_stretch_against_its_own_friction():
    # 40 steps: dry until s = 20, a 0.3 patch on 20-30, dry after
    s = np.arange(40.0)
    mu_hat = np.full(40, 0.7)
    loaded = np.zeros(40)
    loaded[[5, 22, 33]] = 1.0  # the first loaded period of each stretch
    mu_hat[22:26] = [0.6, 0.45, 0.32, 0.3]
    mu_hat[26:30] = 0.3
    mu_hat[30:36] = [0.3, 0.3, 0.3, 0.5, 0.66, 0.7]
    mu_hat[36:] = 0.7
    r = _episode("ga-mpc-adaptive", s, mu_hat, loaded, (FrictionPatch(20.0, 30.0, 0.3),))
    got = stretch_settle_times(r)
    assert [st for st, _, _ in got] == [Stretch(0.0, 20.0, 0.7), Stretch(20.0, 30.0, 0.3),
                                        Stretch(30.0, math.inf, 0.7)]
    assert [n for _, _, n in got] == [1, 1, 1]
    dry, wet, after = (v for _, v, _ in got)
    assert dry == 0.0
    assert wet == pytest.approx(2 * 0.05)  # in the band from step 24, loaded first at 22
    assert after == pytest.approx(1 * 0.05)  # 0.66 at step 34 is within 0.05 of 0.7
    assert stretch_settle_times(_episode("ga-mpc", s, None, None)) == []


def test_settle_is_nan_when_never_loaded_or_outside_the_band_at_the_stretch_end():
    s = np.arange(30.0)
    mu_hat = np.full(30, 0.7)
    mu_hat[20:] = 0.5  # the estimate never reaches the patch's 0.3
    loaded = np.zeros(30)
    loaded[21] = 1.0
    r = _episode("mppi-adaptive", s, mu_hat, loaded, (FrictionPatch(20.0, 30.0, 0.3),))
    (dry, before, n_dry), (wet, on_patch, n_wet) = stretch_settle_times(r)  # not beyond 30 m
    assert (dry.mu, wet.mu) == (0.7, 0.3) and (n_dry, n_wet) == (0, 1)
    assert math.isnan(before)  # no loaded period before 20 m
    assert math.isnan(on_patch)  # still 0.2 off the patch's friction at its end


def test_case_table_lists_per_seed_values_and_says_why_a_settle_time_is_missing():
    patches = (FrictionPatch(20.0, 30.0, 0.3),)
    s = np.arange(40.0)
    loaded = np.zeros(40)
    loaded[[5, 22]] = 1.0  # none after 30 m
    settled = _episode("ga-mpc-adaptive", s, np.where((s >= 22) & (s < 30), 0.3, 0.7), loaded,
                       patches)
    stuck = _episode("ga-mpc-adaptive", s, np.where(s >= 22, 0.5, 0.7), loaded, patches)
    stuck.spec = dataclasses.replace(stuck.spec, seed=1)
    short = _episode("ga-mpc-adaptive", s[:25], np.where(s[:25] >= 22, 0.3, 0.7), loaded[:25],
                     patches)  # ends on the patch
    short.spec = dataclasses.replace(short.spec, seed=2)
    rows = study_rows("wet", [_episode("ga-mpc", s, None, None, patches, "off_road"),
                              settled, stuck, short])
    assert len(rows) == 1 + 3 + 3 + 2 and rows[0]["s_start"] == ""
    lines = case_table(rows).splitlines()
    assert lines[2] == "| ga-mpc | 0.7 | off_road | 12.50 | 1.20 | - |"
    cell = lines[3].split(" | ")[-1]
    assert cell.split("<br>") == [
        "s 0 m to 20 m, mu 0.7: 0.00 / 0.00 / 0.00",
        "s 20 m to 30 m, mu 0.3: 0.00 / not settled / 0.00",
        "s 30 m to the end, mu 0.7: unloaded / unloaded / not reached |"]


def test_config_pairs_each_planner_with_its_twin_and_checks_them():
    assert adaptive_twin("mppi:n_iter=2") == "mppi-adaptive:n_iter=2"
    config = FrictionStudyConfig(planners=("ga-mpc:n_pop=20",), mus=(0.3,), seeds=(0,))
    assert config.policies == ("ga-mpc:n_pop=20", "ga-mpc-adaptive:n_pop=20")
    sweeps = dict(config.sweeps())
    assert list(sweeps) == ["friction", "wet_patch", "turn2_mu0.2"]
    assert [e.scenario for e in sweeps["friction"].episodes()] == ["friction"] * 2
    assert sweeps["turn2_mu0.2"].episodes()[0].plant_friction().at([250.0])[0] == 0.2
    with pytest.raises(ValueError, match="takes ga-mpc and mppi"):
        FrictionStudyConfig(planners=("pure-pursuit",))
    with pytest.raises(ValueError, match="n_pop"):
        FrictionStudyConfig(planners=("ga-mpc:n_pop=3",))


def test_script_writes_tables_csv_and_figures(tmp_path, capsys):
    from scripts import friction_study

    out = tmp_path / "fs"
    assert friction_study.main(["--planners", "ga-mpc:n_pop=12,n_gen=2", "--mus", "0.3",
                                "--seeds", "0", "--time-limit", "20", "--out", str(out),
                                "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "config.json", "settle.csv", "settling.png", "signals_turn2_mu0.2.png",
        "signals_wet_patch.png", "table.md"]
    with (out / "settle.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    adaptive = [r for r in rows if r["case"] == "friction" and r["s_start"] != ""]
    assert len(adaptive) == 1 and float(adaptive[0]["settle_s"]) < 3.0  # turn 1 at ~16 s
    assert "**friction scenario, plant mu 0.3 everywhere**" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        friction_study.main(["--out", str(out), "--quiet"])  # exists, no --overwrite
    assert "exists" in capsys.readouterr().err
    for bad, field in ((["--mus", "3.0"], "mu"), (["--seeds", "-1"], "--seeds"),
                       (["--time-limit", "0"], "--time-limit")):
        with pytest.raises(SystemExit) as exc:
            friction_study.main([*bad, "--out", str(tmp_path / "bad"), "--quiet"])
        assert exc.value.code == 2 and field in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_the_estimate_panel_draws_the_plant_friction_along_the_road(urban_lap):
    from planners.evaluation.plots import signals_vs_s

    s = np.arange(40.0)
    r = _episode("ga-mpc-adaptive", s, np.full(40, 0.7), np.zeros(40),
                 (FrictionPatch(20.0, 30.0, 0.3),))
    panel = signals_vs_s([r], urban_lap).axes[-1]
    (plant,) = [line for line in panel.get_lines() if line.get_linestyle() == "--"]
    x, y = plant.get_data()
    assert y[x == 10.0] == 0.7 and y[x == 25.0] == 0.3  # the patch, not the dry mu alone
