"""Fit a track to a centreline file and show how well it fits (docs/design.md §2.2).

ga-drive-track lap.csv                   # x,y | lat,lon | x_m,y_m,w_tr_right_m,w_tr_left_m
ga-drive-track ride.gpx --png ride.png   # GPX track (needs ga-drive[tracks])
ga-drive-track lap.csv --knots knots.csv # also write the knots, to load as a track
ga-drive-track procedural:17             # a generated urban road (procedural-17.png)
ga-drive-track osm helsinki.osm --at 60.1665,24.9397   # an OSM city block (needs ga-drive[osm])

Prints the lap length, the fit's residual and the smallest radius, and draws the fit over
the points (PNG, ``<file>_fit.png`` by default). A file that fails the quality gate prints
the error and exits with 2; ``--allow-crossing``, ``--max-residual``, ``--max-closing-gap``
and ``--no-radius-check`` lift its checks. ``procedural:N`` draws the generated road of seed
N over its analytic centreline (``procedural-N.png``); it is not fitted, so the fit's
options do not apply to it. ``osm PATH --at LAT,LON`` fits the block of an OpenStreetMap
extract at that point (docs/design.md §2.7; PATH may name a shipped extract) and draws it
over the block's streets (``osm-LAT,LON.png``).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ga_drive_env.tracks import corners, osm, procedural
from ga_drive_env.tracks.figure import save_fit_figure
from ga_drive_env.tracks.formats import read_centreline
from ga_drive_env.tracks.quality import QualityGate
from ga_drive_env.tracks.track import Track
from planners.cli.parser import CommandParser

FIT_OPTIONS = ("ds", "smoothing", "min_radius", "road_width", "allow_crossing",
               "allow_overlap", "max_residual", "max_closing_gap", "no_radius_check")
"""Argument names of the options that set the fit and its gate (not for ``procedural:N``)."""


def _smoothing(text: str) -> float | None:
    if text == "auto":
        return None
    value = float(text)
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"smoothing must be 'auto' or a length >= 0, got {text}")
    return value


def _osm_main(argv: Sequence[str]) -> int:
    """``ga-drive-track osm PATH --at LAT,LON``: the block's track, its figures and figure."""
    parser = CommandParser(prog="ga-drive-track osm", description=__doc__)
    parser.add_argument("path", help="OSM extract (.osm.pbf or .osm), or a shipped one's name")
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--at", help="LAT,LON of a point in (or near) the block")
    where.add_argument("--list-blocks", metavar="S,W,N,E",
                       help="list the blocks in this box (a point in each, perimeter, area)")
    parser.add_argument("--min-radius", type=float, default=None,
                        help=f"corner radius [m] (default {osm.MIN_RADIUS:g}, reduced if "
                             f"the block needs)")
    parser.add_argument("--png", type=Path, default=None, help="figure (default osm-LAT,LON.png)")
    parser.add_argument("--knots", type=Path, default=None, help="also write the knots CSV")
    args = parser.parse_args(argv)
    try:
        if args.list_blocks is not None:
            box = [float(v) for v in args.list_blocks.split(",")]
            if len(box) != 4:
                raise ValueError(f"--list-blocks must be S,W,N,E, got {args.list_blocks!r}")
            blocks = osm.list_blocks(osm.resolve(args.path), tuple(box))
            for k, b in enumerate(blocks):
                print(f"{k:3d}  --at {b.lat:.6f},{b.lon:.6f}  perimeter {b.perimeter:7.1f} m  "
                      f"area {b.area:8.0f} m2")
            print(f"{len(blocks)} blocks")
            return 0
        path, lat, lon = osm.parse_spec(f"{osm.PREFIX}{args.path}@{args.at}")
        track = osm.block_track(path, lat, lon, min_radius=args.min_radius)
        points = osm.find_block(osm.resolve(path), lat, lon).xy
    except (ValueError, ModuleNotFoundError) as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    return _report(track, points, args.png or Path(f"osm-{lat},{lon}.png"), args.knots,
                   f"block of {Path(path).name} at {lat},{lon}")


def main(argv: Sequence[str] | None = None) -> int:
    """Fit the file, print its figures, write the figure (and the knots); 2 on a bad track."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["osm"]:
        return _osm_main(argv[1:])
    parser = CommandParser(prog="ga-drive-track", description=__doc__)
    parser.add_argument("file", help="centreline file (.csv or .gpx), or procedural:N")
    parser.add_argument("--ds", type=float, default=4.0, help="knot spacing [m]")
    parser.add_argument("--smoothing", type=_smoothing, default=None,
                        help="'auto' (default), 0 for the paper's direct fit, or a smoothing "
                             "length [m]")
    parser.add_argument("--min-radius", type=float, default=corners.DEFAULT_MIN_RADIUS,
                        help="radius a clean polyline's tighter corners are rounded to, 0 to "
                             "keep them [m]")
    parser.add_argument("--road-width", type=float, default=None, help="nominal road width [m]")
    parser.add_argument("--png", type=Path, default=None, help="figure (default <file>_fit.png)")
    parser.add_argument("--knots", type=Path, default=None, help="also write the knots CSV")
    parser.add_argument("--allow-crossing", action="store_true",
                        help="accept a centreline that crosses itself (a bridge)")
    parser.add_argument("--allow-overlap", action="store_true",
                        help="accept a road whose parts overlap (edges that cross)")
    parser.add_argument("--max-residual", type=float, default=QualityGate.max_residual,
                        help="largest rms residual accepted [m]")
    parser.add_argument("--max-closing-gap", type=float, default=QualityGate.max_closing_gap,
                        help="largest gap bridged between the last and first point [m]")
    parser.add_argument("--no-radius-check", action="store_true",
                        help="accept turns tighter than the road's half width")
    args = parser.parse_args(argv)

    try:
        seed = procedural.seed_of(args.file)
        if seed is not None:
            fit_options = [f"--{name.replace('_', '-')}" for name in FIT_OPTIONS
                           if getattr(args, name) != parser.get_default(name)]
            if fit_options:
                raise ValueError(f"{', '.join(fit_options)}: the fit's options apply only to "
                                 f"a centreline file, not to {args.file}")
            road = procedural.generate(seed)
            return _report(road.track, road.samples, args.png or Path(f"procedural-{seed}.png"),
                           args.knots, f"generated by procedural_track({seed})")
        args.file = Path(args.file)
        gate = QualityGate(max_closing_gap=args.max_closing_gap, max_residual=args.max_residual,
                           allow_crossing=args.allow_crossing,
                           allow_overlap=args.allow_overlap,
                           check_turn_radius=not args.no_radius_check)
        line = read_centreline(args.file)
        points = line.xy
        if line.knots is not None:  # knots are read back as they are, not fitted
            track = Track.from_file(args.file)
        else:
            kw = {} if args.road_width is None else {"road_width": args.road_width}
            track = Track.from_file(args.file, ds=args.ds, smoothing=args.smoothing,
                                    min_radius=args.min_radius, gate=gate, **kw)
    except ValueError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    return _report(track, points, args.png or Path(f"{args.file.stem}_fit.png"), args.knots,
                   f"fitted from {args.file.name} ds={args.ds}")


def _report(track: Track, points: np.ndarray, png: Path, knots: Path | None,
            origin: str) -> int:
    """Print the track's figures, draw it over ``points``, write its knots if asked."""
    radius, s_radius = track.smallest_radius()
    print(f"{track.name}: lap {track.length:.2f} m, {track.n_knots} knots")
    if track.fit_report is not None:
        print(f"fit: {track.fit_report.summary()}")
        for c in track.fit_report.corners:
            print(f"  corner at s = {c.s:.1f} m ({c.x:.2f}, {c.y:.2f}): turn {c.turn_deg:.0f} "
                  f"deg, radius {c.original_radius:.2f} m rounded to {c.radius:g} m (fitted "
                  f"{c.fitted_radius:.2f} m), points moved up to {c.displacement:.2f} m")
    print(f"smallest radius {radius:.2f} m at s = {s_radius:.1f} m")
    left, right = track.half_widths(np.linspace(0.0, track.length, 2000))
    print(f"road: left edge {left.min():.2f}-{left.max():.2f} m, right edge "
          f"{right.min():.2f}-{right.max():.2f} m from the centreline")
    save_fit_figure(track, points, png)
    print(f"wrote {png}")
    if knots is not None:
        track.write_knots_csv(knots, comment=origin)
        print(f"wrote {knots}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
