"""Procedural urban roads: determinism across processes and CPUs' libm, the gate, the ranges."""

from __future__ import annotations

import logging
import math
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ga_drive_env  # noqa: F401  (registers the env)
from ga_drive_env.tracks import procedural, quality
from ga_drive_env.tracks.portable_math import SIN_COS_LIMIT, atan, sin_cos
from ga_drive_env.tracks.procedural import generate, procedural_track
from ga_drive_env.tracks.quality import QualityGate
from ga_drive_env.tracks.track import load_track
from planners.cli import track as track_cli

ROOT = Path(__file__).resolve().parents[2]
SAMPLE_SEEDS = range(20)
DIGEST_SEEDS = (0, 3, 17, 74)
"""Seeds hashed in two processes; 74's first draw is redrawn (its lap is too short)."""

DIGEST_CODE = """
import hashlib, sys
import numpy as np
from ga_drive_env.tracks.procedural import procedural_track

def digest(seeds):
    h = hashlib.sha256()
    for seed in seeds:
        t = procedural_track(seed)
        for a in (t.s_knots, t.points, t.tangents, t.width_left, t.width_right):
            h.update(b"-" if a is None else np.ascontiguousarray(a).tobytes())
        h.update(repr((t.name, t.road_width, t.bound_low, t.bound_high)).encode())
    return h.hexdigest()
"""


def digest(seeds) -> str:
    scope: dict = {}
    exec(DIGEST_CODE, scope)
    return scope["digest"](seeds)


def test_a_seed_gives_the_same_bits_in_another_process_with_the_other_libm():
    # glibc's plain (non-FMA) sin/cos/atan differ from its FMA ones in the last bit on some
    # arguments: the child uses them, and numba's generic code; the road must not change
    env = dict(os.environ, GLIBC_TUNABLES="glibc.cpu.hwcaps=-AVX2,-FMA",
               NUMBA_CPU_NAME="generic", PYTHONPATH=str(ROOT))
    code = DIGEST_CODE + f"\nprint(digest({DIGEST_SEEDS!r}))"
    run = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, check=True,
                         capture_output=True, text=True, timeout=300)
    assert run.stdout.strip() == digest(DIGEST_SEEDS)


def test_the_digest_sees_a_change_of_seed():
    assert digest((0,)) != digest((1,))


@pytest.mark.parametrize("seed", SAMPLE_SEEDS)
def test_roads_pass_the_gate_and_stay_in_their_ranges(seed):
    road = generate(seed)
    track = road.track
    assert track.name == f"procedural:{seed}"
    assert road.shape in procedural.SHAPES
    quality.check_track(track, QualityGate())
    assert procedural.LAP_MIN <= track.length <= procedural.LAP_MAX
    # the spline overshoots an arc's curvature by a^2 / 12 on 1 m knots: 0.3 % at 5 m
    assert track.smallest_radius()[0] >= procedural.RADIUS_MIN * (1.0 - 0.005)
    left, right = track.half_widths(np.linspace(0.0, track.length, 3000))
    if track.constant_width:
        assert procedural.WIDTH_RANGE[0] <= track.road_width <= procedural.WIDTH_RANGE[1]
    else:
        for side in (left, right):
            assert procedural.SIDE_WIDTH_RANGE[0] <= side.min()
            assert side.max() <= procedural.SIDE_WIDTH_RANGE[1]
    # s = 0 in the middle of the longest straight: no curvature within 1 m of it
    assert np.abs(track.curvature(np.linspace(-1.0, 1.0, 41))).max() < 1e-9
    first, last = road.pieces[0], road.pieces[-1]  # the two halves of that straight
    assert first.curvature == last.curvature == 0.0
    assert first.length == pytest.approx(last.length)
    others = [p.length for p in road.pieces[1:-1] if p.curvature == 0.0]
    assert first.length + last.length >= max(others)
    assert track.fit_hausdorff < 1e-3


@pytest.mark.parametrize("seed", (3, 8))
def test_the_track_follows_the_analytic_centreline(seed):
    road = generate(seed)
    track = road.track
    start = np.cumsum([0.0] + [p.length for p in road.pieces])
    assert start[-1] == pytest.approx(track.length, abs=1e-9)
    sigma = np.arange(0.0, track.length, 0.37)  # off the knots
    k = np.searchsorted(start, sigma, side="right") - 1
    exact = np.array([road.pieces[j].at(s - start[j])[:2] for j, s in zip(k, sigma,
                                                                          strict=True)])
    # s is the centreline's arc length (within 1 mm), and the line is the analytic one
    assert np.abs(track.position(sigma) - exact).max() < 1e-3
    _, y = track.to_frenet(exact[:, 0], exact[:, 1])
    assert np.abs(y).max() < 1e-4
    # closed: the end of the last piece is the start of the first
    x, y_end, tx, ty = road.pieces[-1].at(road.pieces[-1].length)
    assert math.dist((x, y_end), track.points[0]) < 1e-9
    assert math.dist((tx, ty), track.tangents[0]) < 1e-12


def test_a_short_draw_is_redrawn_from_the_next_sub_stream_and_logged(caplog):
    procedural._generate.cache_clear()
    with caplog.at_level(logging.INFO, logger=procedural.__name__):
        road = generate(74)
    assert road.redraws and "outside [250, 1500] m" in road.redraws[0]
    assert any("procedural:74 draw 0 redrawn" in r.getMessage() for r in caplog.records)
    assert procedural.LAP_MIN <= road.track.length <= procedural.LAP_MAX
    assert generate(5).redraws == ()


@pytest.mark.parametrize("seed", (-1, 2**31, 1.5, "3", True, None))
def test_bad_seeds_raise_naming_seed_and_its_range(seed):
    with pytest.raises(ValueError, match=r"seed must be an int in \[0, 2147483647\]"):
        procedural_track(seed)


def test_load_track_takes_the_procedural_form():
    assert load_track("procedural:3") is procedural_track(3)
    for spec in ("procedural:-1", "procedural:x", "procedural:", "procedural:2147483648"):
        with pytest.raises(ValueError, match="seed must be an int"):
            load_track(spec)
    with pytest.raises(ValueError, match="'procedural:N'"):
        load_track("nowhere")


def test_the_env_drives_a_procedural_road():
    env = gym.make("GaDrive/UrbanLap-v0", track="procedural:3")
    obs, _ = env.reset(seed=0)
    assert env.unwrapped.track is procedural_track(3)
    for _ in range(5):
        obs, reward, terminated, truncated, _ = env.step(np.zeros(2, dtype=np.float32))
    assert np.isfinite(obs).all() and math.isfinite(reward)
    assert not (terminated or truncated)
    env.close()


def test_ga_drive_track_draws_a_procedural_road(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert track_cli.main(["procedural:3", "--knots", "k.csv"]) == 0
    assert (tmp_path / "procedural-3.png").stat().st_size > 0
    assert "procedural:3: lap" in capsys.readouterr().out
    assert np.array_equal(load_track(str(tmp_path / "k.csv")).points, procedural_track(3).points)
    assert track_cli.main(["procedural:3", "--ds", "2"]) == 2
    assert "--ds" in capsys.readouterr().err


def test_portable_trig_matches_libm_to_a_few_ulp():
    rng = np.random.default_rng(0)
    for angle in rng.uniform(-SIN_COS_LIMIT, SIN_COS_LIMIT, 2000).tolist():
        s, c = sin_cos(angle)
        assert abs(s - math.sin(angle)) < 4e-15 and abs(c - math.cos(angle)) < 4e-15
    for t in rng.uniform(-30.0, 30.0, 2000).tolist() + [0.0, 1.0, -1.0, 1e300]:
        assert abs(atan(t) - math.atan(t)) < 1e-15
    with pytest.raises(ValueError, match="angle"):
        sin_cos(5.0)
