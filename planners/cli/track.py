"""Fit a track to a centreline file and show how well it fits (docs/design.md §2.2).

ga-drive-track lap.csv                   # x,y | lat,lon | x_m,y_m,w_tr_right_m,w_tr_left_m
ga-drive-track ride.gpx --png ride.png   # GPX track (needs ga-drive[tracks])
ga-drive-track lap.csv --knots knots.csv # also write the knots, to load as a track

Prints the lap length, the fit's residual and the smallest radius, and draws the fit over
the points (PNG, ``<file>_fit.png`` by default). A file that fails the quality gate prints
the error and exits with 2; ``--allow-crossing``, ``--max-residual``, ``--max-closing-gap``
and ``--no-radius-check`` lift its checks.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ga_drive_env.tracks.figure import save_fit_figure
from ga_drive_env.tracks.formats import read_centreline
from ga_drive_env.tracks.quality import QualityGate
from ga_drive_env.tracks.track import Track
from planners.cli.parser import CommandParser


def _smoothing(text: str) -> float | None:
    if text == "auto":
        return None
    value = float(text)
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"smoothing must be 'auto' or a length >= 0, got {text}")
    return value


def main(argv: Sequence[str] | None = None) -> int:
    """Fit the file, print its figures, write the figure (and the knots); 2 on a bad track."""
    parser = CommandParser(prog="ga-drive-track", description=__doc__)
    parser.add_argument("file", type=Path, help="centreline file (.csv or .gpx)")
    parser.add_argument("--ds", type=float, default=4.0, help="knot spacing [m]")
    parser.add_argument("--smoothing", type=_smoothing, default=None,
                        help="'auto' (default), 0 for the paper's direct fit, or a smoothing "
                             "length [m]")
    parser.add_argument("--road-width", type=float, default=None, help="nominal road width [m]")
    parser.add_argument("--png", type=Path, default=None, help="figure (default <file>_fit.png)")
    parser.add_argument("--knots", type=Path, default=None, help="also write the knots CSV")
    parser.add_argument("--allow-crossing", action="store_true",
                        help="accept a centreline that crosses itself (a bridge)")
    parser.add_argument("--max-residual", type=float, default=QualityGate.max_residual,
                        help="largest rms residual accepted [m]")
    parser.add_argument("--max-closing-gap", type=float, default=QualityGate.max_closing_gap,
                        help="largest gap bridged between the last and first point [m]")
    parser.add_argument("--no-radius-check", action="store_true",
                        help="accept turns tighter than the road's half width")
    args = parser.parse_args(argv)

    try:
        gate = QualityGate(max_closing_gap=args.max_closing_gap, max_residual=args.max_residual,
                           allow_crossing=args.allow_crossing,
                           check_turn_radius=not args.no_radius_check)
        line = read_centreline(args.file)
        points = line.xy
        if line.knots is not None:  # knots are read back as they are, not fitted
            track = Track.from_file(args.file)
        else:
            kw = {} if args.road_width is None else {"road_width": args.road_width}
            track = Track.from_file(args.file, ds=args.ds, smoothing=args.smoothing, gate=gate,
                                    **kw)
    except ValueError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    radius, s_radius = track.smallest_radius()
    print(f"{track.name}: lap {track.length:.2f} m, {track.n_knots} knots")
    if track.fit_report is not None:
        print(f"fit: {track.fit_report.summary()}")
    print(f"smallest radius {radius:.2f} m at s = {s_radius:.1f} m")
    left, right = track.half_widths(np.linspace(0.0, track.length, 2000))
    print(f"road: left edge {left.min():.2f}-{left.max():.2f} m, right edge "
          f"{right.min():.2f}-{right.max():.2f} m from the centreline")
    png = args.png or Path(f"{args.file.stem}_fit.png")
    save_fit_figure(track, points, png)
    print(f"wrote {png}")
    if args.knots is not None:
        track.write_knots_csv(args.knots, comment=f"fitted from {args.file.name} ds={args.ds}")
        print(f"wrote {args.knots}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
