"""Procedural urban roads (docs/design.md §2.6): a gallery figure, or a check of many seeds.

python -m scripts.make_road_gallery              # docs/figures/procedural_roads.png, seeds 0-11
python -m scripts.make_road_gallery --check 1000 # seeds 0-999 through the gate, timed

``--check N`` generates seeds 0..N-1 in this process (one road of another seed first, so
that no timing includes numba's start-up), re-runs the quality gate on each, and prints the
count that pass, the time per road (median and max), the ranges of lap length, smallest
radius and road width, and how many draws were redrawn and why.
"""

from __future__ import annotations

import argparse
import re
import statistics
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ga_drive_env.tracks import procedural, quality
from ga_drive_env.tracks.figure import gallery_figure
from ga_drive_env.tracks.quality import QualityGate

GALLERY = Path("docs/figures/procedural_roads.png")
"""Where the gallery is written, from the repository root."""
GALLERY_SEEDS = range(12)
"""Seeds drawn in the gallery (4 x 3 panels)."""


def write_gallery(path: Path) -> None:
    """Draw :data:`GALLERY_SEEDS`' roads with seed, shape, length and smallest radius."""
    roads = [procedural.generate(seed) for seed in GALLERY_SEEDS]
    titles = []
    for seed, road in zip(GALLERY_SEEDS, roads, strict=True):
        radius, _ = road.track.smallest_radius()
        titles.append(f"seed {seed}: {road.shape}, {road.track.length:.0f} m, "
                      f"r min {radius:.1f} m")
    path.parent.mkdir(parents=True, exist_ok=True)
    gallery_figure([r.track for r in roads], titles).savefig(path)
    print(f"wrote {path}")


def check(n: int) -> int:
    """Generate and gate seeds 0..n-1, print the figures; 1 if any road fails the gate."""
    procedural.generate(procedural.SEED_MAX)  # numba's start-up, outside the timings
    times, lengths, radii, widths, failed = [], [], [], [], []
    redrawn, reasons, shapes = 0, Counter(), Counter()
    for seed in range(n):
        start = time.perf_counter()
        road = procedural.generate(seed)
        times.append(time.perf_counter() - start)
        track = road.track
        try:
            quality.check_track(track, QualityGate())
        except ValueError as exc:
            failed.append(f"seed {seed}: {exc}")
        lengths.append(track.length)
        radii.append(track.smallest_radius()[0])
        left, right = track.half_widths(np.linspace(0.0, track.length, 2000))
        widths.append((float((left + right).min()), float((left + right).max()),
                       float(min(left.min(), right.min())), float(max(left.max(), right.max()))))
        shapes[road.shape] += 1
        redrawn += bool(road.redraws)
        reasons.update(re.sub(r"-?\d+(\.\d+)?", "#", why) for why in road.redraws)
    w = np.array(widths)
    print(f"{n - len(failed)} of {n} roads (seeds 0-{n - 1}) pass the quality gate")
    for line in failed:
        print(f"  FAILED {line}")
    print(f"time per road: median {statistics.median(times) * 1e3:.0f} ms, max "
          f"{max(times) * 1e3:.0f} ms")
    print(f"lap length {min(lengths):.1f}-{max(lengths):.1f} m; smallest radius "
          f"{min(radii):.2f}-{max(radii):.2f} m; full width {w[:, 0].min():.2f}-"
          f"{w[:, 1].max():.2f} m, each side {w[:, 2].min():.2f}-{w[:, 3].max():.2f} m")
    print(f"{redrawn} seeds redrew, {sum(reasons.values())} draws in all:")
    for why, count in reasons.most_common():
        print(f"  {count:5d}  {why}")
    print("shapes: " + ", ".join(f"{k} {v}" for k, v in sorted(shapes.items())))
    return 1 if failed else 0


def main(argv: Sequence[str] | None = None) -> int:
    """Write the gallery, or with ``--check N`` check seeds 0..N-1."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", type=int, metavar="N", help="check seeds 0..N-1 instead")
    parser.add_argument("--out", type=Path, default=GALLERY, help="gallery PNG")
    args = parser.parse_args(argv)
    if args.check is not None:
        if args.check < 1:
            parser.error(f"--check must be >= 1, got {args.check}")
        return check(args.check)
    write_gallery(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
