"""Figure helpers and what the figures tell a reader: legends, names, limits, percentiles."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from ga_drive_env.kernels.obstacles import IO_A, IO_B, IO_S, IO_VS, IO_Y, NO
from ga_drive_env.state import IX_S, IX_VX, NX
from planners.evaluation.episode import EpisodeResult, EpisodeSpec
from planners.evaluation.plots import (
    _line_styles,
    _obstacle_labels,
    compute_time,
    top_view,
    traffic_frames,
)

DT = 0.05


def episode(v_ref, seed):
    spec = SimpleNamespace(policy="ga-mpc", v_ref=v_ref, mu=0.7, seed=seed)
    return SimpleNamespace(spec=spec)


def test_seeds_of_a_configuration_share_colour_and_one_label():
    results = [episode(v, seed) for v in (4.0, 8.0) for seed in (0, 1, 2)]
    styles = _line_styles(results)
    assert [label for _, label in styles] == [
        "ga-mpc v=4 mu=0.7", None, None, "ga-mpc v=8 mu=0.7", None, None]
    assert [colour for colour, _ in styles] == ["C0"] * 3 + ["C1"] * 3


def recorded(n_steps=100, names=("A", "B"), closest=(30, 70), plan_times=None, plans=False,
             policy="ga-mpc", seed=0):
    """A made-up traffic episode at 8 m/s on the centreline; obstacle j is nearest at step
    ``closest[j]`` (gap 0.5 m there, growing 0.1 m per step away from it)."""
    k = np.arange(n_steps + 1)
    states = np.zeros((n_steps + 1, NX))
    states[:, IX_S] = 8.0 * DT * k
    states[:, IX_VX] = 8.0
    obstacles = np.zeros((n_steps + 1, len(names), NO))
    clearances = np.empty((n_steps + 1, len(names)))
    for j, kj in enumerate(closest):
        obstacles[:, j, IO_S] = states[kj, IX_S] + 4.0 + 3.0 * DT * (k - kj)
        obstacles[:, j, IO_Y] = -1.3
        obstacles[:, j, IO_VS] = 3.0
        obstacles[:, j, IO_A], obstacles[:, j, IO_B] = 2.0, 1.0
        clearances[:, j] = 0.5 + 0.1 * np.abs(k - kj)
    plan = np.tile(states[0], (21, 1)) if plans else None
    return EpisodeResult(
        spec=EpisodeSpec(policy, "traffic", 8.0, 0.7, seed), t=DT * k, states=states,
        inputs=np.zeros((n_steps, 2)), obstacles=obstacles, clearances=clearances,
        plan_times=np.full(n_steps, 2e-3) if plan_times is None else plan_times,
        stage_costs=np.zeros(n_steps), plans=[plan] * n_steps, termination="time_limit",
        metrics={}, obstacle_names=tuple(names))


def legend_texts(legend) -> list[str]:
    return [t.get_text() for t in legend.get_texts()]


def test_obstacles_are_labelled_by_name_or_else_by_number():
    assert _obstacle_labels(recorded()) == ["obstacle A (3 m/s)", "obstacle B (3 m/s)"]
    unnamed = recorded()
    unnamed.obstacle_names = ()
    assert _obstacle_labels(unnamed) == ["obstacle 1 (3 m/s)", "obstacle 2 (3 m/s)"]
    static = recorded(names=("parked",), closest=(30,))
    static.obstacles[:, 0, IO_VS] = 0.0
    assert _obstacle_labels(static) == ["obstacle parked (static)"]


def test_traffic_frames_show_each_closest_approach_and_name_everything(urban_lap):
    fig = traffic_frames(recorded(), urban_lap, n_frames=4)
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert len(titles) == 4
    assert any(t.startswith("t = 1.5 s") and "closest approach to obstacle A, gap 0.50 m" in t
               for t in titles)
    assert any(t.startswith("t = 3.5 s") and "closest approach to obstacle B, gap 0.50 m" in t
               for t in titles)
    texts = legend_texts(fig.legends[0])
    for label in ("ego (now)", "obstacle A (3 m/s)", "obstacle B (3 m/s)", "road edges"):
        assert label in texts
    assert any(t.startswith("obstacle motion over 2.4 s") for t in texts)
    assert not any("planned horizon" in t for t in texts)  # this episode has no plans
    with_plans = legend_texts(traffic_frames(recorded(plans=True), urban_lap).legends[0])
    assert any("planned horizon" in t for t in with_plans)


def test_top_view_legend_names_the_lines_turns_and_obstacles(urban_lap):
    fig = top_view(recorded(plans=True), urban_lap, plan_every=20)
    texts = legend_texts(fig.axes[0].get_legend())
    assert "planned horizon, every 20th step (1 s)" in texts
    assert "closed loop (driven path)" in texts and "end: time_limit" in texts
    assert [t for t in texts if t.startswith("T")] == [
        f"T{t.number}: turn {t.number} apex (R {t.min_radius:.1f} m)" for t in urban_lap.turns()]
    assert {"obstacle A (3 m/s)", "obstacle B (3 m/s)"} <= set(texts)
    annotations = {child.get_text() for child in fig.axes[0].texts}
    assert {"A", "B"} <= annotations


def test_compute_time_explains_its_limit_and_percentiles():
    times = np.arange(1.0, 101.0) * 1e-3  # 1, 2, ..., 100 ms after a first call of 5 s
    fig = compute_time([recorded(n_steps=101, plan_times=np.r_[5.0, times]),
                        recorded(n_steps=101, plan_times=np.r_[5.0, times[::-1]], seed=1)])
    ax = fig.axes[0]
    texts = legend_texts(ax.get_legend())
    # both seeds together, the first calls left out: 200 calls of 1..100 ms; median 50.5,
    # p95 1 + 0.95 * 99 = 95.05
    assert texts[0] == ("ga-mpc v=8 mu=0.7: median 50.5 ms, p95 95 ms, max 100 ms "
                        "(200 calls, 2 episodes)")
    assert texts[1] == "real-time limit: control period 50 ms (20 Hz)"
    levels = sorted(round(float(line.get_ydata()[0]), 6) for line in ax.get_lines()
                    if len(line.get_ydata()) == 2)
    assert levels == [50.0, pytest.approx(95.05)]  # the limit and the p95 line
    note = " ".join(t.get_text() for t in fig.texts)
    assert "95th percentile" in note and "control period" in note and "first call" in note
    crosses = [line for line in ax.get_lines() if line.get_marker() == "x"]
    assert [list(line.get_ydata()) for line in crosses] == [[5000.0], [5000.0]]
