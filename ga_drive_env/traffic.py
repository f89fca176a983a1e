"""Randomised scenarios: parked, slow and oncoming cars and a friction patch drawn from a seed.

``scenario="random"`` makes the env draw a new layout at every reset from its seeded
``np_random`` (:func:`sample_layout`): the same seed gives the same layout on any machine
(PCG64 draws and arithmetic only). What is drawn, and in which ranges, is a
:class:`TrafficConfig` (``EnvConfig.traffic``):

* parked cars at the kerb on either side, anywhere on the route, a share of them just before
  or inside a corner;
* slow cars in either lane, driving along the road;
* oncoming cars in the left lane, driving against the ego (``v_s < 0``), each timed to meet the
  ego at a drawn point of the route, and at times beside a parked car on the right (the ego
  then has to wait for it or squeeze past);
* a patch of lower friction, and the reference speed.

The route is the stretch the episode drives, ``laps`` times the lap from the start (s = 0).

A layout that no driver could pass is rejected by the feasibility rule of :func:`infeasibility`
and drawn again (up to ``max_draws`` times, each reason logged):

1. *start*: every obstacle starts at least ``start_clearance`` ahead of the ego (along the
   road, either way round the lap);
2. *static corridor*: at every station of the route (every 0.5 m) the parked cars leave the
   ego's CoG a free interval inside the planners' bounds, the ego's half width plus
   ``margin`` away from every parked car whose length overlaps the ego's there;
3. *no ghosts*: no two obstacles whose lateral extents overlap (plus ``margin``) come closer
   along the road than their half lengths plus ``margin`` while the ego drives the route at
   v_ref (and 10 s more): obstacles move at constant speed and would drive through each
   other.

Moving cars may block the road for a while (a slow car beside a parked one, an oncoming car
beside a parked one): the ego can wait for them, so the rule does not count them.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

from ga_drive_env.checks import check_int, check_real
from ga_drive_env.friction import FrictionPatch, FrictionProfile
from ga_drive_env.obstacles import EllipseObstacle
from ga_drive_env.tracks.track import Track

log = logging.getLogger(__name__)

CAR_A, CAR_B = 2.0, 1.0
"""Semi-axes of every drawn car along and across the road [m] (the paper's obstacles)."""
KERB_GAP = 0.2
"""Gap between a parked car and the kerb [m]."""
CORNER_SHARE = 0.35
"""Share of parked cars placed just before or inside a corner [-]."""
CORNER_LEAD = 15.0
"""Largest distance before a corner of a parked car placed 'before' it [m]."""
STATION_STEP = 0.5
"""Spacing of the stations of the static-corridor rule [m]."""
TIME_STEP = 0.2
"""Time step of the no-ghosts rule [s]."""
AFTER_ROUTE = 10.0
"""Time the no-ghosts rule looks beyond the ego's route time at v_ref [s]."""
ROUTE_END_GAP = 10.0
"""No obstacle is placed in the last metres of the route [m]."""


@dataclass(frozen=True)
class TrafficConfig:
    """What a random scenario draws, and in which ranges (``EnvConfig.traffic``).

    Count ranges are inclusive integer pairs, speed and length ranges (low, high) floats.
    """

    parked: tuple[int, int] = (1, 3)
    """Parked cars [-]."""
    slow: tuple[int, int] = (0, 1)
    """Slow cars, in either lane [-]."""
    oncoming: tuple[int, int] = (0, 1)
    """Oncoming cars, in the left lane [-]."""
    beside_parked: float = 0.5
    """Probability that an oncoming car meets the ego beside a parked car on the right (one
    parked car more) [-]."""
    v_ref: tuple[float, float] = (6.0, 10.0)
    """Reference speed [m/s] (the env's ``v_ref``, when given, replaces the draw)."""
    slow_speed: tuple[float, float] = (2.0, 5.0)
    """Speed of a slow car [m/s]."""
    oncoming_speed: tuple[float, float] = (3.0, 8.0)
    """Speed of an oncoming car [m/s]."""
    patch_probability: float = 0.25
    """Probability of a patch of lower friction on the route [-]."""
    patch_mu: tuple[float, float] = (0.4, 0.6)
    """Friction on the patch [-]."""
    patch_length: tuple[float, float] = (20.0, 50.0)
    """Length of the patch [m]."""
    start_clearance: float = 25.0
    """Free road ahead of the ego's start [m] (rule 1)."""
    margin: float = 0.3
    """Lateral margin of rules 2 and 3, and longitudinal margin of rule 3 [m]."""
    max_draws: int = 200
    """Draws before giving up on a feasible layout [-]."""

    def __post_init__(self) -> None:
        owner = "TrafficConfig"
        for name in ("parked", "slow", "oncoming"):
            low, high = _pair(owner, name, getattr(self, name))
            check_int(owner, f"{name}[0]", low, 0, MAX_CARS)
            check_int(owner, f"{name}[1]", high, low, MAX_CARS)
        for name, top in (("v_ref", 40.0), ("slow_speed", 40.0), ("oncoming_speed", 40.0),
                          ("patch_mu", 2.0), ("patch_length", 1000.0)):
            low, high = _pair(owner, name, getattr(self, name))
            check_real(owner, f"{name}[0]", low, 0.0, top, low_open=True)
            check_real(owner, f"{name}[1]", high, low, top)
        for name in ("beside_parked", "patch_probability"):
            check_real(owner, name, getattr(self, name), 0.0, 1.0)
        check_real(owner, "start_clearance", self.start_clearance, CAR_A, 1000.0)
        check_real(owner, "margin", self.margin, 0.0, 5.0)
        check_int(owner, "max_draws", self.max_draws, 1, 100_000)

    @property
    def min_route(self) -> float:
        """Shortest route a layout is drawn on: the start's clearance, a car and the end [m]."""
        return self.start_clearance + 2.0 * CAR_A + ROUTE_END_GAP + 10.0

    @property
    def max_obstacles(self) -> int:
        """Most obstacles of one layout [-]."""
        return self.parked[1] + self.slow[1] + 2 * self.oncoming[1]

    @classmethod
    def from_data(cls, data: dict, where: str) -> TrafficConfig:
        """From a JSON object of the fields (lists for the ranges); unknown keys raise."""
        allowed = [f.name for f in fields(cls)]
        if not isinstance(data, dict) or set(data) - set(allowed):
            raise ValueError(f"{where}: traffic settings take {allowed}, got {data!r}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})


MAX_CARS = 16
"""Most cars of one kind in a layout [-]."""


def _pair(owner: str, name: str, value) -> tuple:
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise TypeError(f"{owner}.{name} must be a (low, high) pair, got {value!r}")
    return tuple(value)


class Layout(NamedTuple):
    """One drawn scenario.

    Attributes:
        v_ref: reference speed [m/s].
        obstacles: the cars at t = 0, curvilinear frame.
        friction: the plant's friction along the road.
        draws: draws it took (1: the first was feasible) [-].
    """

    v_ref: float
    obstacles: tuple[EllipseObstacle, ...]
    friction: FrictionProfile
    draws: int


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def _count(rng: np.random.Generator, bounds: tuple[int, int]) -> int:
    return int(rng.integers(bounds[0], bounds[1] + 1))


def _parked(track: Track, s: float, side: int, name: str) -> EllipseObstacle:
    """A car parked at the kerb of ``side`` (+1 left, -1 right) at ``s`` [m]."""
    left, right = track.half_widths(s)
    half = float(left if side > 0 else right)
    return EllipseObstacle(s=s % track.length, y=side * (half - CAR_B - KERB_GAP),
                           a=CAR_A, b=CAR_B, name=name)


def lane_offset(track: Track, route: float, side: int) -> float:
    """Lateral offset of the centre of the lane of ``side`` (+1 left, -1 right) [m].

    Half the narrowest half width of that side on the route: a moving car keeps its offset.
    """
    s = np.arange(0.0, route + STATION_STEP, STATION_STEP)
    left, right = track.half_widths(s)
    return side * 0.5 * float(np.min(left if side > 0 else right))


def _parked_s(rng: np.random.Generator, track: Track, first: float, last: float) -> float:
    """Abscissa of a parked car: a share just before or inside a corner of the route."""
    corners = [t for t in track.turns() if first <= t.s_start <= last]
    if corners and rng.uniform() < CORNER_SHARE:
        turn = corners[int(rng.integers(len(corners)))]
        if rng.uniform() < 0.5:
            return turn.s_start - _uniform(rng, (0.0, CORNER_LEAD))
        end = turn.s_end if turn.s_end > turn.s_start else turn.s_end + track.length
        return _uniform(rng, (turn.s_start, min(end, last)))
    return _uniform(rng, (first, last))


def draw_layout(track: Track, traffic: TrafficConfig, route: float,
                rng: np.random.Generator, v_ref: float | None = None,
                base_mu: float = 0.7) -> Layout:
    """One layout on the route [0, ``route``] of ``track``, feasible or not (see the module).

    Args:
        track: the road.
        traffic: what to draw.
        route: length of the route from s = 0 [m], at most the lap.
        rng: the draws' generator.
        v_ref: the reference speed, or None to draw it [m/s].
        base_mu: friction away from the patch [-].
    """
    v = _uniform(rng, traffic.v_ref) if v_ref is None else float(v_ref)
    first, last = traffic.start_clearance, route - ROUTE_END_GAP
    cars: list[EllipseObstacle] = []
    for k in range(_count(rng, traffic.parked)):
        side = 1 if rng.uniform() < 0.5 else -1
        cars.append(_parked(track, _parked_s(rng, track, first, last), side,
                            f"parked {k + 1} {'left' if side > 0 else 'right'}"))
    for k in range(_count(rng, traffic.slow)):
        side = 1 if rng.uniform() < 0.5 else -1
        cars.append(EllipseObstacle(
            s=_uniform(rng, (first, max(first, 0.6 * last))) % track.length,
            y=lane_offset(track, route, side), v_s=_uniform(rng, traffic.slow_speed),
            a=CAR_A, b=CAR_B, name=f"slow {k + 1} {'left' if side > 0 else 'right'}"))
    for k in range(_count(rng, traffic.oncoming)):
        speed = _uniform(rng, traffic.oncoming_speed)
        meet = _uniform(rng, (first + CAR_A, last))  # where the ego meets it [m]
        cars.append(EllipseObstacle(
            s=(meet + speed * meet / max(v, 1.0)) % track.length,
            y=lane_offset(track, route, 1), v_s=-speed, a=CAR_A, b=CAR_B,
            name=f"oncoming {k + 1}"))
        if rng.uniform() < traffic.beside_parked:
            cars.append(_parked(track, meet, -1, f"parked beside oncoming {k + 1}"))
    patches: tuple[FrictionPatch, ...] = ()
    if rng.uniform() < traffic.patch_probability:
        length = min(_uniform(rng, traffic.patch_length), route - 4.0)
        start = _uniform(rng, (2.0, route - length - 2.0))
        patches = (FrictionPatch(start, start + length, _uniform(rng, traffic.patch_mu)),)
    return Layout(v, tuple(cars), FrictionProfile(base=base_mu, patches=patches), 1)


def _ahead(track: Track, s: float) -> float:
    """Distance from the start (s = 0) to ``s`` along the road, in [0, L) [m]."""
    return s % track.length


def infeasibility(layout: Layout, track: Track, route: float, traffic: TrafficConfig,
                  ego_a: float, ego_b: float) -> str | None:
    """Why no driver could pass ``layout`` (the module's rules), or None if it is feasible.

    Args:
        layout: the drawn scenario.
        track: the road.
        route: length of the route from s = 0 [m].
        traffic: the settings (``start_clearance``, ``margin``).
        ego_a: ego semi-axis along the road [m].
        ego_b: ego semi-axis across the road [m].
    """
    length = track.length
    cars = layout.obstacles
    for car in cars:
        ahead = _ahead(track, car.s)
        if min(ahead, length - ahead) < traffic.start_clearance:
            return (f"start: {car.name} is {min(ahead, length - ahead):.1f} m from the ego's "
                    f"start (< start_clearance {traffic.start_clearance:g} m)")
    parked = [c for c in cars if c.v_s == 0.0]
    if parked:
        stations = np.arange(0.0, route, STATION_STEP)
        low, high = track.bounds(stations)
        for k, sigma in enumerate(stations):
            blocked = []
            for car in parked:
                gap = abs((car.s - sigma + 0.5 * length) % length - 0.5 * length)
                if gap < car.a + ego_a:
                    reach = car.b + ego_b + traffic.margin
                    blocked.append((car.y - reach, car.y + reach, car.name))
            if blocked and not _free(float(low[k]), float(high[k]), blocked):
                names = ", ".join(b[2] for b in blocked)
                return (f"static corridor: no room for the ego at s = {sigma:.1f} m beside "
                        f"{names}")
    horizon = route / layout.v_ref + AFTER_ROUTE
    t = np.arange(0.0, horizon + TIME_STEP, TIME_STEP)
    for i, a in enumerate(cars):
        for b in cars[i + 1:]:
            if abs(a.y - b.y) >= a.b + b.b + traffic.margin:
                continue
            rel = (b.s - a.s) + (b.v_s - a.v_s) * t
            along = np.abs((rel + 0.5 * length) % length - 0.5 * length)
            if float(along.min()) < a.a + b.a + traffic.margin:
                when = float(t[int(np.argmin(along))])
                return f"ghosts: {a.name} and {b.name} would drive through each other at t = " \
                       f"{when:.1f} s"
    return None


def _free(low: float, high: float, blocked: list[tuple[float, float, str]]) -> bool:
    """Whether [low, high] keeps a point outside every blocked interval."""
    edges = sorted((b[0], b[1]) for b in blocked)
    y = low
    for start, end in edges:
        if start > y:
            return True
        y = max(y, end)
        if y > high:
            return False
    return y <= high


def sample_layout(track: Track, traffic: TrafficConfig, route: float,
                  rng: np.random.Generator, ego_a: float, ego_b: float,
                  v_ref: float | None = None, base_mu: float = 0.7) -> Layout:
    """The first feasible layout of up to ``traffic.max_draws`` draws (see the module).

    Args:
        track: the road.
        traffic: what to draw.
        route: length of the route from s = 0 [m], at most the lap.
        rng: the draws' generator.
        ego_a: the ego's semi-axis along the road [m].
        ego_b: the ego's semi-axis across the road [m].
        v_ref: the reference speed, or None to draw it [m/s].
        base_mu: friction away from the patch [-].

    Raises:
        ValueError: no feasible layout within ``max_draws`` draws (the settings ask for more
            than the road holds), naming the last reason.
    """
    reason = ""
    for draw in range(1, traffic.max_draws + 1):
        layout = draw_layout(track, traffic, route, rng, v_ref, base_mu)
        reason = infeasibility(layout, track, route, traffic, ego_a, ego_b)
        if reason is None:
            return layout._replace(draws=draw)
        log.debug("layout %d on %s rejected: %s", draw, track.name, reason)
    raise ValueError(f"TrafficConfig: no feasible layout on {track.name!r} within max_draws = "
                     f"{traffic.max_draws} draws (route {route:.0f} m); the last was rejected "
                     f"by the rule '{reason}': draw fewer cars or raise max_draws")
