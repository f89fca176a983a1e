"""City blocks from the shipped OpenStreetMap extract (issue #25; docs/design.md §2.7)."""

from __future__ import annotations

import hashlib
import subprocess
import sys

import numpy as np
import pytest

from ga_drive_env.tracks import formats, osm
from ga_drive_env.tracks.track import Track, load_track

EXTRACT = osm.DATA_DIR / "helsinki.osm"
BLOCKS = {  # a point in each block, its lap [m], the radius its corners are rounded to [m]
    (60.1665, 24.9397): (477.9, 8.0),
    (60.1665, 24.9457): (434.3, 8.0),
    (60.1673, 24.9433): (510.8, 8.0),
    (60.1681, 24.9397): (666.9, 6.8),
}


@pytest.fixture(scope="module")
def block() -> Track:
    return load_track("osm:helsinki.osm@60.1673,24.9433")


def test_the_extract_holds_drivable_streets_only():
    ways = osm.read_ways(EXTRACT)
    assert len(ways) == 217
    assert {w.tags["highway"] for w in ways} <= set(osm.STREET_WIDTHS)
    assert "footway" not in EXTRACT.read_text(encoding="utf-8")


@pytest.mark.parametrize(("point", "expected"), list(BLOCKS.items()))
def test_blocks_chosen_by_point_fit_and_pass_the_gate(point, expected):
    track = osm.block_track("helsinki.osm", *point)
    length, radius = expected
    assert track.length == pytest.approx(length, abs=0.1)
    assert {c.radius for c in track.fit_report.corners} == {radius}
    assert track.smallest_radius()[0] > max(track.half_widths(track.s_knots)[0])
    assert track.name == f"osm:helsinki.osm@{point[0]},{point[1]}"


def test_the_block_contains_the_point_and_follows_the_streets(block):
    found = osm.find_block(EXTRACT, 60.1673, 24.9433)
    assert found.distance == 0.0
    from shapely.geometry import Point, Polygon
    assert Polygon(found.xy).contains(Point(0.0, 0.0))  # projected about the point
    # the boundary points lie on the streets, projected about the point
    from shapely.geometry import LineString, MultiLineString
    lines = [LineString(formats.local_tangent_plane(*np.array(w.lat_lon).T, (60.1673, 24.9433)))
             for w in osm.read_ways(EXTRACT)]
    streets = MultiLineString(lines)
    d = np.array([streets.distance(Point(p)) for p in found.xy])
    assert np.median(d) < 1e-6 and d.max() < 0.2  # resampling cuts a corner by 0.18 m at most
    # away from the rounded corners the centreline is the streets' centreline
    _, y = block.to_frenet(found.xy[:, 0], found.xy[:, 1])
    assert np.median(np.abs(y)) < 0.05


def test_widths_come_from_the_tags():
    assert osm.street_width({"highway": "residential", "width": "7.5"}) == 7.5
    assert osm.street_width({"highway": "residential", "width": "7.5 m"}) == 7.5
    assert osm.street_width({"highway": "primary", "lanes": "3"}) == 3 * osm.LANE_WIDTH
    assert osm.street_width({"highway": "tertiary", "width": "wide"}) == 8.0
    assert osm.street_width({"highway": "living_street", "width": "2"}) == osm.MIN_WIDTH
    found = osm.find_block(EXTRACT, 60.1673, 24.9433)
    assert set(np.unique(found.widths)) <= {osm.street_width(w.tags)
                                           for w in osm.read_ways(EXTRACT)}
    track = osm.block_track(EXTRACT, 60.1673, 24.9433)
    left, right = track.half_widths(track.s_knots)
    np.testing.assert_array_equal(left, right)
    assert left.min() >= 0.5 * found.widths.min() - 1e-9
    assert left.max() <= 0.5 * found.widths.max() + 1e-9
    assert left.max() > left.min()  # streets of different classes


def test_the_same_point_gives_the_same_track_in_another_process(block):
    code = ("import hashlib, numpy as np; from ga_drive_env.tracks.track import load_track; "
            "t = load_track('osm:helsinki.osm@60.1673,24.9433'); print(hashlib.sha256("
            "np.concatenate([t.s_knots, t.points.ravel(), t.tangents.ravel(), "
            "t.width_left]).tobytes()).hexdigest())")
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout.strip()
    here = hashlib.sha256(np.concatenate([block.s_knots, block.points.ravel(),
                                          block.tangents.ravel(), block.width_left]
                                         ).tobytes()).hexdigest()
    assert child == here


def test_named_errors(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match=r"60.1689, 24.9469 is in no block .* 148 m away"):
        osm.block_track(EXTRACT, 60.1689, 24.9469)
    with pytest.raises(ValueError, match=r"the block at 60.1705, 24.9385 .* fails with "
                                         r"min_radius = 8, .* m: the corner at"):
        osm.block_track(EXTRACT, 60.1705, 24.9385)
    paths = tmp_path / "paths.osm"
    paths.write_text('<?xml version="1.0"?><osm version="0.6">'
                     '<node id="1" lat="60.0" lon="24.0"/><node id="2" lat="60.001" lon="24.0"/>'
                     '<way id="3"><nd ref="1"/><nd ref="2"/><tag k="highway" v="footway"/></way>'
                     '</osm>', encoding="utf-8")
    with pytest.raises(ValueError, match="paths.osm: the extract has no drivable streets"):
        osm.block_track(paths, 60.0, 24.0)
    with pytest.raises(ValueError, match="no such OSM extract"):
        osm.block_track(tmp_path / "missing.osm", 60.0, 24.0)
    with pytest.raises(ValueError, match="'osm:PATH@LAT,LON'"):
        load_track("osm:helsinki.osm@60.1")
    monkeypatch.setitem(sys.modules, "osmium", None)
    with pytest.raises(ModuleNotFoundError, match=r"pip install 'ga-drive\[osm\]'"):
        osm.read_ways(EXTRACT)


def test_ga_drive_track_osm_fits_and_draws(tmp_path, capsys):
    from planners.cli.track import main

    png = tmp_path / "block.png"
    assert main(["osm", "helsinki.osm", "--at", "60.1665,24.9457", "--png", str(png)]) == 0
    out = capsys.readouterr().out
    assert "lap 434.31 m" in out and "corners rounded to 8 m" in out
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert main(["osm", "helsinki.osm", "--at", "60.1689,24.9469", "--png", str(png)]) == 2
    assert "in no block" in capsys.readouterr().err


def test_a_block_loads_through_gym_make():
    import gymnasium as gym

    import ga_drive_env  # noqa: F401  (registers the env)

    env = gym.make("GaDrive/UrbanLap-v0", track="osm:helsinki.osm@60.1665,24.9397",
                   scenario="lap")
    env.reset(seed=0)
    assert env.unwrapped.track.length == pytest.approx(477.9, abs=0.1)
    env.close()


BOX = (60.1660, 24.9380, 60.1720, 24.9480)
"""The box the extract was cut to (scripts/cut_osm_extract.py)."""


def test_list_blocks_gives_a_point_inside_each_block():
    import shapely

    blocks = osm.list_blocks(EXTRACT, BOX)
    assert len(blocks) == 12
    assert [(-b.lat, b.lon) for b in blocks] == sorted((-b.lat, b.lon) for b in blocks)
    for b in blocks[:4]:
        found = osm.find_block(EXTRACT, b.lat, b.lon)
        assert found.distance == 0.0
        ring = shapely.geometry.Polygon(found.xy)
        assert ring.length == pytest.approx(b.perimeter, rel=0.01)  # resampled: corners cut
    with pytest.raises(ValueError, match="SOUTH,WEST,NORTH,EAST"):
        osm.list_blocks(EXTRACT, (60.17, 24.94, 60.16, 24.95))


def test_ga_drive_track_osm_lists_blocks(capsys):
    from planners.cli.track import main

    assert main(["osm", "helsinki.osm", "--list-blocks", ",".join(map(str, BOX))]) == 0
    out = capsys.readouterr().out
    assert out.count("--at 60.1") == 12 and out.endswith("12 blocks\n")
