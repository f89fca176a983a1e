"""An oncoming car meets the ego beside a parked car: what does a planner do? (docs/oncoming.md).

On the urban lap's first straight (the ego starts at s = 0 on the centreline at v_ref; turn 1
is near s = 134 m) a car is parked on the right at ``s = PARKED_S``, ``y = -1.3 m``, and a car
comes the other way in the left lane (``y = +1.3 m``, ``v_s = -v_oncoming``). The 0.6 m left
between the two is narrower than the ego (1.9 m), so the ego must pass the parked car before the
oncoming car gets there, or wait behind it. Each case times the meeting: the oncoming car
reaches the parked car ``offset`` seconds after the ego would at constant ``v_ref``
(negative: before). Both obstacles move at constant speed and do not react (the env's
obstacles); the planners predict them by the same constant-speed extrapolation.

An episode ends when the ego has driven ``distance`` metres (a fraction of a lap), or on a
collision, off the road, or at the time limit ``distance / v_ref + patience``; the outcome is
``passed``, ``collision``, ``off_road``, ``loss_of_control`` or ``stalled`` (time limit).
Per case: the outcome, the obstacle hit, the smallest clearance to each car, the lowest
speed and the time spent waiting (speed below ``WAIT_SPEED``).

Examples:
    python -m scripts.oncoming_study                       # GA-MPC, 7 offsets x 3 speeds
    python -m scripts.oncoming_study --offsets 2 --speeds 6 --figure /tmp/onc.png
    python -m scripts.oncoming_study --policy ga-mpc:n_steps=40 --speeds 6 --no-figure
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

from ga_drive_env import ENV_ID
from ga_drive_env.checks import check_positive
from ga_drive_env.obstacles import EllipseObstacle
from ga_drive_env.state import IX_VX
from ga_drive_env.tracks.track import load_track
from planners.context import PolicyContext
from planners.evaluation.episode import EpisodeResult, run_episode
from planners.evaluation.report import markdown_table
from planners.registry import make_policy

PARKED_S = 60.0
"""Abscissa of the parked car [m]: 7.5 s from the start at 8 m/s, well before turn 1."""
LANE_Y = 1.3
"""Lateral offset of either car from the centreline [m] (parked right, oncoming left)."""
WAIT_SPEED = 0.5
"""The ego counts as waiting below this speed [m/s]."""
OUTCOMES = {"lap_complete": "passed", "time_limit": "stalled"}
"""Env terminations renamed for the table (the others keep theirs)."""
COLUMNS = (("offset_s", "offset [s]", "{:+g}"), ("v_oncoming", "v_onc [m/s]", "{:g}"),
           ("v_ref", "v_ref [m/s]", "{:g}"), ("outcome", "outcome", "{}"), ("hit", "hit", "{}"),
           ("min_gap_parked_m", "min gap parked [m]", "{:.2f}"),
           ("min_gap_oncoming_m", "min gap oncoming [m]", "{:.2f}"),
           ("min_speed", "min speed [m/s]", "{:.2f}"), ("waiting_s", "waiting [s]", "{:.1f}"),
           ("time_s", "time [s]", "{:.1f}"))
"""The table's (key, header, format) columns."""
FIGURE = Path("docs/figures/oncoming/failure.png")
"""Where the figure of one failure goes by default."""


@dataclass(frozen=True)
class MeetingCase:
    """One meeting: when the oncoming car reaches the parked car, how fast, the ego's speed."""

    offset: float
    """Oncoming car at the parked car minus ego there at constant v_ref [s]."""
    v_oncoming: float
    """Speed of the oncoming car [m/s], > 0 (it moves towards decreasing s)."""
    v_ref: float = 8.0
    """Ego reference (and start) speed [m/s], > 0."""

    def __post_init__(self) -> None:
        check_positive("MeetingCase", "v_oncoming", self.v_oncoming)
        check_positive("MeetingCase", "v_ref", self.v_ref)
        if not (math.isfinite(self.offset) and PARKED_S / self.v_ref + self.offset >= 0.0):
            raise ValueError(f"MeetingCase.offset must be finite and >= -{PARKED_S / self.v_ref:g}"
                             f" s (the ego's time to the parked car), got {self.offset!r}")

    def obstacles(self) -> tuple[EllipseObstacle, EllipseObstacle]:
        """The parked car and the oncoming car at t = 0."""
        meet = PARKED_S / self.v_ref + self.offset
        return (EllipseObstacle(s=PARKED_S, y=-LANE_Y, name="parked"),
                EllipseObstacle(s=PARKED_S + self.v_oncoming * meet, y=LANE_Y,
                                v_s=-self.v_oncoming, name="oncoming"))


def run_case(case: MeetingCase, policy: str = "ga-mpc", seed: int = 0, distance: float = 200.0,
             patience: float = 20.0) -> EpisodeResult:
    """One episode of ``case`` with ``policy``, over ``distance`` [m], ``patience`` [s] spare."""
    check_positive("run_case", "distance", distance)
    check_positive("run_case", "patience", patience)
    length = load_track("urban_lap").length
    env = gym.make(ENV_ID, scenario="lap", obstacles=case.obstacles(), v_ref=case.v_ref,
                   laps=distance / length, time_limit=distance / case.v_ref + patience)
    try:
        return run_episode(env, make_policy(policy, PolicyContext.from_env(env)), seed)
    finally:
        env.close()


def summary(case: MeetingCase, result: EpisodeResult) -> dict:
    """The table's row of one episode."""
    clearance = result.clearances.min(axis=0)
    hit = [name for name, c in zip(result.obstacle_names, clearance, strict=True) if c < 0.0]
    speed = result.states[:, IX_VX]
    dt = float(result.t[1] - result.t[0])
    return {"offset_s": case.offset, "v_oncoming": case.v_oncoming, "v_ref": case.v_ref,
            "outcome": OUTCOMES.get(result.termination, result.termination),
            "hit": ",".join(hit) or "-",
            "min_gap_parked_m": float(clearance[0]), "min_gap_oncoming_m": float(clearance[1]),
            "min_speed": float(speed.min()),
            "waiting_s": float(np.count_nonzero(speed[1:] < WAIT_SPEED) * dt),
            "time_s": float(result.t[-1])}


def table(rows: Sequence[dict]) -> str:
    """The rows as a Markdown table."""
    return markdown_table(rows, COLUMNS)


def write_figure(result: EpisodeResult, path: Path) -> None:
    """Frames of ``result`` at its closest approaches (ego trail, plan, both cars)."""
    import matplotlib

    matplotlib.use("Agg")
    from planners.evaluation.plots import traffic_frames

    path.parent.mkdir(parents=True, exist_ok=True)
    fig = traffic_frames(result, load_track("urban_lap"), n_frames=4, view=70.0)
    fig.savefig(path)


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The study's command line."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", default="ga-mpc", help="policy string (default ga-mpc)")
    parser.add_argument("--offsets", type=float, nargs="+", default=[-3, -2, -1, 0, 1, 2, 3],
                        help="meeting offsets [s]")
    parser.add_argument("--speeds", type=float, nargs="+", default=[4.0, 6.0, 8.0],
                        help="oncoming speeds [m/s]")
    parser.add_argument("--v-refs", type=float, nargs="+", default=[8.0],
                        help="ego reference speeds [m/s]")
    parser.add_argument("--seed", type=int, default=0, help="seed of env and policy")
    parser.add_argument("--distance", type=float, default=200.0, help="ego distance [m]")
    parser.add_argument("--figure", type=Path, default=FIGURE, help="where the figure goes")
    parser.add_argument("--figure-case", type=float, nargs=2, default=[2.0, 6.0],
                        metavar=("OFFSET", "SPEED"),
                        help="the failed case drawn (default +2 s, 6 m/s; if it is not in the "
                             "grid or passed, the first failure, collisions first)")
    parser.add_argument("--no-figure", action="store_true", help="write no figure")
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the grid, print the table, draw one failure."""
    args = parse_args(argv)
    cases = [MeetingCase(o, v, r) for r in args.v_refs for v in args.speeds
             for o in args.offsets]
    rows, failures, drawn = [], [], None
    for case in cases:
        result = run_case(case, args.policy, args.seed, args.distance)
        row = summary(case, result)
        rows.append(row)
        print(f"offset {case.offset:+g} s, v_oncoming {case.v_oncoming:g} m/s: "
              f"{row['outcome']}", file=sys.stderr, flush=True)
        if row["outcome"] != "passed":
            failures.append((row["outcome"] != "collision", len(failures), result))
            if [case.offset, case.v_oncoming] == args.figure_case and drawn is None:
                drawn = result
    print(f"policy {args.policy}, seed {args.seed}, {args.distance:g} m, parked car at "
          f"s = {PARKED_S:g} m\n")
    print(table(rows))
    if failures and not args.no_figure:
        write_figure(drawn or min(failures, key=lambda f: f[:2])[2], args.figure)
        print(f"\nfigure: {args.figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
