"""The quality gate's overlap rule: two parts of the road closer than their widths (#25).

The hand-made hairpin: a road that runs out and back on itself along two legs 4 m apart
(centrelines), joined at either end by loops of 8 m corners; the centreline never crosses
itself and no turn is tighter than the road, but a 5.5 m road's edges cross.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from test_track_corners import polyline, resample

from ga_drive_env.tracks import quality
from ga_drive_env.tracks.procedural import procedural_track
from ga_drive_env.tracks.quality import QualityGate
from ga_drive_env.tracks.track import Track

HAIRPIN = resample(polyline(np.array(
    [(-30, 2), (100, 2), (100, 40), (160, 40), (160, -40), (130, -40), (130, -2), (0, -2),
     (0, -40), (-60, -40), (-60, 40), (-30, 40)], dtype=float), (8.0,) * 12), 0.5)[0]
"""Legs along y = 2 (east) and y = -2 (west), 4 m apart, for x in [0, 100]."""


def test_a_hairpin_whose_legs_run_closer_than_the_road_is_wide_is_refused():
    with pytest.raises(ValueError, match="the road overlaps itself") as info:
        Track.from_points(HAIRPIN)
    message = str(info.value)
    assert "QualityGate(allow_overlap=True)" in message
    x, y, s1, s2 = map(float, re.search(r"at \((\S+), (\S+)\): its right edge at s = (\S+) m "
                                        r"and s = (\S+) m cross", message).groups())
    assert 0.0 <= x <= 100.5 and abs(y) <= 2.0  # between the legs
    track = Track.from_points(HAIRPIN, gate=QualityGate(allow_overlap=True))
    legs = track.position(np.array([s1, s2]))
    assert legs[:, 1].min() < -1.5 and legs[:, 1].max() > 1.5  # one s on each leg
    for leg in legs:
        assert math.dist(leg, (x, y)) < 2.75 + 0.5  # the crossing is on that part's edge


def test_the_same_hairpin_on_a_narrower_road_passes():
    track = Track.from_points(HAIRPIN, road_width=3.5, bound_low=-0.75, bound_high=0.75)
    quality.check_overlap(track)


def test_a_fold_with_the_radius_check_lifted_is_an_overlap_too():
    tight = resample(polyline(np.array([(0, 0), (100, 0), (100, 60), (0, 60)], dtype=float),
                              (2.0, 8.0, 8.0, 8.0)), 0.25)[0]
    lifted = QualityGate(check_turn_radius=False)
    with pytest.raises(ValueError, match=r"left edge at s = .* tighter than the road's half "
                                         r"width where check_turn_radius is lifted"):
        Track.from_points(tight, ds=1.0, min_radius=0.0, gate=lifted)
    Track.from_points(tight, ds=1.0, min_radius=0.0,
                      gate=QualityGate(check_turn_radius=False, allow_overlap=True))


def test_the_urban_lap_and_procedural_roads_do_not_overlap():
    quality.check_overlap(Track.urban_lap())
    for seed in range(5):
        quality.check_overlap(procedural_track(seed))


def test_ga_drive_track_names_the_overlap_and_lifts_it(tmp_path, capsys):
    from planners.cli.track import main

    path = tmp_path / "hairpin.csv"
    np.savetxt(path, HAIRPIN, delimiter=",", header="x,y", comments="")
    assert main([str(path), "--png", str(tmp_path / "h.png")]) == 2
    assert "overlaps itself" in capsys.readouterr().err
    assert main([str(path), "--png", str(tmp_path / "h.png"), "--allow-overlap"]) == 0
