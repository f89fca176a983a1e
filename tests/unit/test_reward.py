"""The reward kernel: hand-computed terms, bounds, and the paper-cost mode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ga_drive_env.kernels.reward import NR, REWARD_TERM_NAMES, reward_terms
from ga_drive_env.reward import RewardWeights

W = RewardWeights()
BOUNDS = (-1.75, 1.75)
SHAPED = W.kernel("shaped", BOUNDS, 1.0, 5000.0)
PAPER = W.kernel("paper_cost", BOUNDS, 1.0, 5000.0)


def state(y=0.0, vx=8.0):
    x = np.zeros(8)
    x[1], x[3] = y, vx
    return x


def terms(params, ds=0.4, x=None, u=(0.0, 0.0), v_ref=8.0, gap=math.inf, cost=0.0,
          terminated=False):
    out = np.empty(NR)
    total = reward_terms(params, ds, state() if x is None else x, np.array(u, float), v_ref,
                         0.05, gap, cost, terminated, out)
    return total, dict(zip(REWARD_TERM_NAMES, out, strict=True))


def test_driving_at_v_ref_on_the_centreline_earns_one_per_step():
    total, t = terms(SHAPED)
    assert t["progress"] == pytest.approx(1.0) and total == pytest.approx(1.0)


def test_each_shaped_term_by_hand():
    x = state(y=1.5, vx=6.0)
    _, t = terms(SHAPED, ds=0.2, x=x, u=(0.5, -2500.0), gap=0.5)
    assert t["progress"] == pytest.approx(0.2 / (8.0 * 0.05))
    assert t["speed"] == pytest.approx(-0.5 * (2.0 / 8.0) ** 2)
    rel = 1.5 / 1.75
    assert t["lateral"] == pytest.approx(-0.2 * rel**2 - 1.0 * ((rel - 0.75) / 0.25) ** 2)
    assert t["obstacle"] == pytest.approx(-0.3 * (1.0 - 0.5 / 1.5) ** 2)
    assert t["comfort"] == pytest.approx(-0.05 * 0.5 * (0.25 + 0.25))
    assert t["cost"] == 0.0 and t["terminal"] == 0.0


def test_lateral_uses_the_bound_on_the_ego_side():
    asymmetric = W.kernel("shaped", (-1.0, 2.0), 1.0, 5000.0)
    _, left = terms(asymmetric, x=state(y=1.0))
    _, right = terms(asymmetric, x=state(y=-1.0))
    assert left["lateral"] == pytest.approx(-0.2 * 0.25)
    assert right["lateral"] == pytest.approx(-0.2 - 1.0)


@pytest.mark.parametrize("y, vx, ds, gap", [(50.0, 300.0, 1e6, -5.0), (-50.0, -30.0, -1e6, 0.0)])
def test_shaped_terms_stay_within_their_weights_however_wild_the_step(y, vx, ds, gap):
    total, t = terms(SHAPED, ds=ds, x=state(y, vx), u=(1.0, 5000.0), gap=gap, terminated=True)
    assert abs(t["progress"]) <= W.progress and -W.speed <= t["speed"] <= 0.0
    assert -(W.lateral + W.edge) <= t["lateral"] <= 0.0
    assert -W.obstacle <= t["obstacle"] <= 0.0 and -W.comfort <= t["comfort"] <= 0.0
    assert t["terminal"] == -W.terminal and math.isfinite(total)


def test_paper_cost_mode_is_progress_minus_scaled_stage_cost():
    total, t = terms(PAPER, ds=0.4, cost=0.3, terminated=True)
    assert t["progress"] == pytest.approx(0.4) and t["cost"] == pytest.approx(-0.3 * 20 / 3)
    assert t["speed"] == 0.0 and total == pytest.approx(0.4 - 2.0 - W.terminal)


@pytest.mark.parametrize("field, value, error", [
    ("speed", -1.0, ValueError), ("terminal", math.inf, ValueError), ("comfort", "1", TypeError),
    ("edge_start", 1.0, ValueError), ("obstacle_distance", 0.0, ValueError),
    ("lateral", True, TypeError)])
def test_bad_weights_name_the_field(field, value, error):
    with pytest.raises(error, match=f"RewardWeights.{field}"):
        RewardWeights(**{field: value})
