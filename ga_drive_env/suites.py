"""Benchmark suites as data (``data/suites.json``): named, versioned lists of episodes.

A suite is either

* ``procedural``: episode ``i`` drives the procedural road ``procedural:<road_seed_start + i>``
  for ``route_m`` metres with a random scenario (:mod:`ga_drive_env.traffic`, the suite's
  ``traffic`` settings) drawn from the reset seed ``scenario_seed_start + i``;
* ``paper``: the paper's fixed scenarios, each at its reference speeds and frictions, seed 0.

``urban-train`` and ``urban-test`` are disjoint in their road seeds and in their scenario
seeds (:func:`check_disjoint`); a held-out suite is for evaluation only (training drives the
urban lap's scenarios, ``planners.training``). A suite's ``version`` changes whenever its
episodes do, and every row of a suite run records suite and episode.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from typing import NamedTuple

from ga_drive_env.scenarios import SCENARIO_NAMES, get_scenario
from ga_drive_env.tracks.procedural import LAP_MIN, PREFIX, SEED_MAX
from ga_drive_env.traffic import TrafficConfig

SUITE_KINDS = ("procedural", "paper")
"""What a suite holds (see the module docstring)."""


class SuiteEpisode(NamedTuple):
    """Episode ``index`` of a suite: the env's keywords and the reset seed.

    Attributes:
        suite: the suite's name.
        index: the episode's place in the suite [-].
        env_kwargs: ``gym.make`` keywords of its env.
        seed: the reset seed (env and policy) [-].
    """

    suite: str
    index: int
    env_kwargs: dict
    seed: int


@dataclass(frozen=True)
class Suite:
    """One suite of ``data/suites.json`` (keys: the fields but ``name``)."""

    name: str
    version: int
    description: str
    kind: str
    size: int = 0
    """Episodes of a procedural suite [-] (a paper suite's come from the scenarios)."""
    road_seed_start: int = 0
    """Road seed of episode 0 (procedural)."""
    scenario_seed_start: int = 0
    """Reset seed of episode 0 (procedural)."""
    route_m: float = 250.0
    """Distance each episode drives [m] (procedural)."""
    held_out: bool = False
    """Never used by training (``urban-test``)."""
    traffic: TrafficConfig = field(default_factory=TrafficConfig)
    """What each episode's random scenario draws (procedural)."""

    def __post_init__(self) -> None:
        where = f"suite {self.name!r}"
        if self.kind not in SUITE_KINDS:
            raise ValueError(f"{where}: kind must be one of {SUITE_KINDS}, got {self.kind!r}")
        for key in ("version", "size", "road_seed_start", "scenario_seed_start"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{where}: {key} must be an integer >= 0, got {value!r}")
        if self.kind == "procedural":
            if self.size < 1:
                raise ValueError(f"{where}: size must be >= 1, got {self.size!r}")
            for key in ("road_seed_start", "scenario_seed_start"):
                if getattr(self, key) + self.size - 1 > SEED_MAX:
                    raise ValueError(f"{where}: {key} + size - 1 must be <= {SEED_MAX}, got "
                                     f"{getattr(self, key) + self.size - 1}")
            if not 0.0 < self.route_m <= LAP_MIN:
                raise ValueError(f"{where}: route_m must be in (0, {LAP_MIN:g}] m (the "
                                 f"shortest procedural lap), got {self.route_m!r}")

    @property
    def road_seeds(self) -> range:
        """The procedural road seeds of the suite's episodes."""
        return range(self.road_seed_start, self.road_seed_start + self.size)

    @property
    def scenario_seeds(self) -> range:
        """The reset seeds of the suite's procedural episodes."""
        return range(self.scenario_seed_start, self.scenario_seed_start + self.size)

    def __len__(self) -> int:
        return self.size if self.kind == "procedural" else len(_paper_grid())

    def episode(self, index: int) -> SuiteEpisode:
        """Episode ``index`` in [0, len(suite)); ValueError naming the range otherwise."""
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(self):
            raise ValueError(f"episode of suite {self.name!r} must be in [0, {len(self) - 1}], "
                             f"got {index!r}")
        if self.kind == "paper":
            scenario, v_ref, mu = _paper_grid()[index]
            return SuiteEpisode(self.name, index,
                                {"scenario": scenario, "v_ref": v_ref, "mu": mu}, 0)
        return SuiteEpisode(self.name, index, {
            "scenario": "random", "track": f"{PREFIX}{self.road_seeds[index]}",
            "distance": self.route_m, "traffic": self.traffic},
            self.scenario_seeds[index])

    def episodes(self, n: int | None = None) -> list[SuiteEpisode]:
        """The first ``n`` episodes (all when None); ValueError if the suite has fewer."""
        n = len(self) if n is None else n
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= len(self):
            raise ValueError(f"episodes of suite {self.name!r} must be in [1, {len(self)}], "
                             f"got {n!r}")
        return [self.episode(i) for i in range(n)]


@cache
def _paper_grid() -> tuple[tuple[str, float, float], ...]:
    """(scenario, v_ref, mu) of every paper experiment, in the scenarios' order."""
    return tuple((name, v, mu) for name in SCENARIO_NAMES
                 for v in get_scenario(name).v_refs for mu in get_scenario(name).mus)


def _suite(name: str, entry: dict) -> Suite:
    where = f"suite {name!r}"
    allowed = {"version", "description", "kind", "size", "road_seed_start",
               "scenario_seed_start", "route_m", "held_out", "traffic"}
    if not isinstance(entry, dict) or set(entry) - allowed:
        raise ValueError(f"{where}: keys must be among {sorted(allowed)}, got {entry!r}")
    data = dict(entry)
    if "traffic" in data:
        data["traffic"] = TrafficConfig.from_data(data["traffic"], f"{where}, traffic")
    return Suite(name=name, **data)


@cache
def suites() -> dict[str, Suite]:
    """Every shipped suite by name, read once from the package data."""
    text = resources.files("ga_drive_env").joinpath("data/suites.json").read_text()
    table = {name: _suite(name, entry) for name, entry in json.loads(text).items()
             if not name.startswith("_")}
    check_disjoint(table.values())
    return table


def get_suite(name: str) -> Suite:
    """The suite called ``name``; ValueError naming the allowed values otherwise."""
    table = suites()
    if name not in table:
        raise ValueError(f"suite must be one of {sorted(table)}, got {name!r}")
    return table[name]


def check_disjoint(table) -> None:
    """ValueError when a held-out suite shares a road or scenario seed with another suite."""
    procedural = [s for s in table if s.kind == "procedural"]
    for held in (s for s in procedural if s.held_out):
        for other in (s for s in procedural if s is not held):
            for seeds in ("road_seeds", "scenario_seeds"):
                a, b = getattr(held, seeds), getattr(other, seeds)
                if a.start < b.stop and b.start < a.stop:
                    raise ValueError(f"suite {held.name!r} is held out but shares {seeds} "
                                     f"[{max(a.start, b.start)}, {min(a.stop, b.stop)}) with "
                                     f"suite {other.name!r}")

