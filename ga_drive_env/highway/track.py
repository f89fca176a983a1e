"""Tracks from highway-env road networks: a lane loop fitted as our CHS (issue 6).

highway-env (``pip install -e '.[highway]'``) builds roads from pieces: ``StraightLane`` and
``CircularLane`` objects between named nodes, ``"a" -> "b" -> ... -> "a"`` for a loop, each
piece holding one lane per lane index. :func:`sample_lane_loop` walks such a loop and samples
one line of it densely with ``lane.position(longitudinal, lateral)``; :meth:`LaneLoop.fit`
turns the samples into a :class:`~ga_drive_env.tracks.track.Track` (arc-length ``s``, eq:res_1 fit).

**Joints.** highway-env's pieces do not meet exactly. On the racetrack's centre line
(lane 0 moved half a lane to the left, the line between its two lanes) the arcs overrun the
next piece by 1-4 degrees, so consecutive pieces overlap by up to 1.20 m along the road and
are offset by up to 0.22 m across it, with heading kinks of up to 4 degrees; lane 1 even
leaves a 2.6 m hole between ``g->h`` and ``h->i`` (docs/design.md §14.1). The fit bridges
every joint the same way: samples within ``drop`` metres of a joint (3 m, on both sides) are
left out, so the least-squares CHS (4 m knots) passes smoothly from one piece to the next
instead of following the kink. Away from the joints the fit is within 1.1 cm of the pieces; at the
joints it deviates from them by up to 15 cm, less than each joint's own mismatch
(:func:`fit_deviation` measures both).

**Length.** The reference length of a loop is the sum of its pieces' lengths along the
sampled line plus, at each joint, the gap between one piece's end and the next one's start
measured along the road (negative where they overlap): 361.01 m for the racetrack's centre
line, whose pieces alone sum to 364.15 m. The fit's length is within 0.01 % of it.

**Orientation.** highway-env's world frame is x right, y up for its kinematics (headings
are counter-clockwise from +x; a positive steering angle turns left), while its pygame view
draws y downward. The racetrack is driven clockwise in the world frame (it looks
counter-clockwise on highway-env's screen), so its Track winds once clockwise:
``theta_c`` falls by 2 pi per lap. That needs no mirroring: the Track, the model and the
cost use ``theta_c`` only through wrapped differences, sines and cosines, and ``y`` stays
positive to the left of travel, which is highway-env's own lateral direction. World
positions and headings therefore pass between highway-env and our frame unchanged.

highway-env is imported lazily (only :func:`racetrack_track` needs it); the other functions
take any object with highway-env's ``RoadNetwork`` / lane interface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ga_drive_env.tracks.track import Track

RACETRACK_ID = "racetrack-v1"
"""highway-env's racetrack, the bridge's default scene. ``racetrack-v1`` is ``racetrack-v0``'s
road (the same lanes, so the same Track), duration and IDM traffic, with highway-env 1.12's
search of neighbour vehicles across connected lane pieces (``neighbour_vehicles_connected_lanes``:
the IDM car also sees a car just past a joint ahead); gymnasium calls ``racetrack-v0`` out of
date and warns at every ``make``."""
DEFAULT_DROP = 3.0
"""Samples within this distance of a joint are left out of the fit [m]."""
DEFAULT_SPACING = 0.05
"""Distance between samples along each piece [m]."""
DEFAULT_DS = 4.0
"""Knot spacing of the fitted CHS [m] (docs/design.md §2.2)."""
RACETRACK_BOUND_MARGIN = 1.0
"""Planner bounds sit this far inside the road edges: half the width of highway-env's 2 m
car, so its body stays on the road while the CoG respects the bound [m]."""


@dataclass(frozen=True, eq=False)
class LaneLoop:
    """One line of a highway-env lane loop, sampled piece by piece in driving order.

    Attributes:
        nodes: the loop's nodes in driving order, first node first (not repeated).
        points: (N, 2) samples kept for the fit: every piece without its ``drop`` metres
            at both ends [m].
        reference: (M, 2) every sample of every piece, joints included [m].
        joint_distance: (M,) distance of each ``reference`` sample from the nearer end of its
            own piece, along it [m].
        joints: (J, 2) midpoint between each piece's end and the next piece's start [m];
            joint k follows piece k.
        joint_gaps: (J,) distance between each piece's end and the next piece's start [m].
        length: reference length, pieces plus signed along-road joint gaps [m].
        lane_width: width of one lane, from the first piece [m].
        n_lanes: lanes per piece, from the first piece [-].
        drop: the ``drop`` the samples were taken with [m].
    """

    nodes: tuple[str, ...]
    points: np.ndarray
    reference: np.ndarray
    joint_distance: np.ndarray
    joints: np.ndarray
    joint_gaps: np.ndarray
    length: float
    lane_width: float
    n_lanes: int
    drop: float

    def fit(self, *, ds: float = DEFAULT_DS, name: str = "highway", road_width: float | None = None,
            bound_low: float | None = None, bound_high: float | None = None) -> Track:
        """Fit a closed CHS to :attr:`points` (:meth:`Track.from_points`).

        ``s = 0`` is the first kept sample, ``drop`` metres into the first piece. The
        returned ``fit_hausdorff`` is about ``drop``: the symmetric distance counts the
        bridged joints, where no sample lies; :func:`fit_deviation` reports the fit itself.

        Args:
            ds: knot spacing [m].
            name: track label.
            road_width: road width [m]; default ``n_lanes * lane_width``.
            bound_low: lower CoG bound [m]; default ``-(road_width / 2 - RACETRACK_BOUND_MARGIN)``.
            bound_high: upper CoG bound [m]; default ``road_width / 2 - RACETRACK_BOUND_MARGIN``.
        """
        width = self.n_lanes * self.lane_width if road_width is None else float(road_width)
        half = 0.5 * width - RACETRACK_BOUND_MARGIN
        return Track.from_points(self.points, ds=ds, name=name, road_width=width,
                                 bound_low=-half if bound_low is None else bound_low,
                                 bound_high=half if bound_high is None else bound_high)


def loop_nodes(network, start: str) -> tuple[str, ...]:
    """Nodes of the loop through ``start``, following each node's only successor.

    Raises:
        ValueError: if a node has no or several successors, or the walk does not return to
            ``start``.
    """
    graph = network.graph
    if start not in graph:
        raise ValueError(f"start node {start!r} is not in the road network {sorted(graph)}")
    nodes = [start]
    while True:
        successors = list(graph.get(nodes[-1], {}))
        if len(successors) != 1:
            raise ValueError(f"node {nodes[-1]!r} has successors {successors}; a lane loop needs "
                             "exactly one per node")
        if successors[0] == start:
            return tuple(nodes)
        if successors[0] in nodes:
            raise ValueError(f"the walk from {start!r} loops back to {successors[0]!r}, not to "
                             f"{start!r}")
        nodes.append(successors[0])


def sample_lane_loop(network, *, start: str = "a", lane_id: int = 0, lateral: float | None = None,
                     spacing: float = DEFAULT_SPACING, drop: float = DEFAULT_DROP) -> LaneLoop:
    """Sample one line of a lane loop: lane ``lane_id`` moved ``lateral`` metres to the left.

    Args:
        network: a highway-env ``RoadNetwork`` whose nodes form one loop through ``start``.
        start: first node.
        lane_id: lane index sampled on every piece.
        lateral: offset from that lane's centre, positive to the left of travel [m]; default
            the centre of the road, ``(n_lanes - 1) * lane_width / 2`` (for the racetrack's
            lane 0: 2.5 m, the line between its two 5 m lanes).
        spacing: sample spacing along each piece [m].
        drop: samples within this distance of a piece's ends are not kept for the fit [m].
    """
    if not (math.isfinite(spacing) and spacing > 0.0):
        raise ValueError(f"spacing must be finite and > 0, got {spacing}")
    if not (math.isfinite(drop) and drop >= 0.0):
        raise ValueError(f"drop must be finite and >= 0, got {drop}")
    nodes = loop_nodes(network, start)
    lanes = [network.graph[a][b] for a, b in zip(nodes, (*nodes[1:], nodes[0]), strict=True)]
    n_lanes = len(lanes[0])
    if not all(lane_id < len(group) for group in lanes):
        raise ValueError(f"lane_id {lane_id} is missing on some piece of the loop")
    width = float(lanes[0][lane_id].width_at(0.0))
    offset = 0.5 * (n_lanes - 1) * width if lateral is None else float(lateral)
    pieces = [group[lane_id] for group in lanes]
    kept, reference, distance = [], [], []
    length = 0.0
    for lane in pieces:
        n = max(int(math.ceil(lane.length / spacing)), 2)
        along = np.linspace(0.0, lane.length, n + 1)
        xy = np.array([lane.position(float(a), offset) for a in along])
        arc = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))
        to_end = np.minimum(arc, arc[-1] - arc)
        kept.append(xy[to_end >= drop - 1e-6])
        reference.append(xy)
        distance.append(to_end)
        length += float(arc[-1])
    ends = np.array([p.position(p.length, offset) for p in pieces])
    starts = np.roll(np.array([p.position(0.0, offset) for p in pieces]), -1, axis=0)
    heading = np.array([p.heading_at(p.length) for p in pieces])
    along_gap = ((starts - ends) * np.column_stack((np.cos(heading), np.sin(heading)))).sum(axis=1)
    points = np.vstack(kept)
    if len(points) < 10:
        raise ValueError(f"drop = {drop} m leaves {len(points)} samples; the pieces are too short")
    return LaneLoop(nodes=nodes, points=points, reference=np.vstack(reference),
                    joint_distance=np.concatenate(distance), joints=0.5 * (ends + starts),
                    joint_gaps=np.hypot(*(starts - ends).T), length=length + float(along_gap.sum()),
                    lane_width=width, n_lanes=n_lanes, drop=float(drop))


def fit_deviation(track: Track, loop: LaneLoop) -> dict[str, float]:
    """How well ``track`` reproduces the loop it was fitted to.

    Returns:
        ``away_m``: largest distance [m] of a reference sample farther than ``loop.drop``
        from a joint to the track's centreline; ``joints_m``: the same within ``drop`` of a
        joint; ``length_error``: ``track.length / loop.length - 1`` [-].
    """
    _, y = track.to_frenet(loop.reference[:, 0], loop.reference[:, 1])
    near = loop.joint_distance <= loop.drop
    return {"away_m": float(np.abs(y[~near]).max()),
            "joints_m": float(np.abs(y[near]).max()) if near.any() else 0.0,
            "length_error": track.length / loop.length - 1.0}


def road_network(env_id: str = RACETRACK_ID):
    """The road network of a highway-env environment, built by one ``reset(seed=0)``."""
    import gymnasium as gym
    import highway_env  # noqa: F401  (registers the highway-env ids)

    env = gym.make(env_id)
    try:
        env.reset(seed=0)
        return env.unwrapped.road.network
    finally:
        env.close()


@lru_cache(maxsize=4)
def racetrack_loop(env_id: str = RACETRACK_ID) -> LaneLoop:
    """The centre line between the lanes of ``env_id``'s loop, sampled from node ``"a"``."""
    return sample_lane_loop(road_network(env_id))


@lru_cache(maxsize=4)
def racetrack_track(env_id: str = RACETRACK_ID) -> Track:
    """Track of ``env_id``'s road: its centre line, road width (2 x 5 m) and bounds (+-4 m).

    Cached: the Track is immutable and the road does not depend on the env's seed.
    """
    return racetrack_loop(env_id).fit(name=env_id)
