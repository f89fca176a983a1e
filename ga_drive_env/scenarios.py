"""The paper's scenarios as data (``data/scenarios.json``), and their validation."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from importlib import resources

from ga_drive_env.obstacles import EllipseObstacle


@dataclass(frozen=True)
class ScenarioSpec:
    """One experiment of the paper (sec:res).

    Attributes:
        name: scenario name ("lap", "friction", "parked", "traffic").
        description: one line on what it reproduces.
        v_refs: the paper's reference speeds for this experiment [m/s].
        default_v_ref: the env's v_ref when none is given [m/s].
        mus: the paper's plant friction values [-]; the first that equals 0.7, else the
            last, is the env's default.
        start_s: the ego's start abscissa [m].
        obstacles: obstacles at t = 0, in the curvilinear frame.
    """

    name: str
    description: str
    v_refs: tuple[float, ...]
    default_v_ref: float
    mus: tuple[float, ...]
    start_s: float
    obstacles: tuple[EllipseObstacle, ...]

    def __post_init__(self) -> None:
        if not self.v_refs or min(self.v_refs) < 0:
            raise ValueError(f"ScenarioSpec.v_refs must be non-empty and >= 0, got {self.v_refs}")
        if not self.mus or min(self.mus) <= 0:
            raise ValueError(f"ScenarioSpec.mus must be non-empty and > 0, got {self.mus}")

    @property
    def default_mu(self) -> float:
        """Plant friction when none is given: dry road (0.7) if listed, else the last [-]."""
        return 0.7 if 0.7 in self.mus else self.mus[-1]


def _obstacle(entry: dict) -> EllipseObstacle:
    keys = ("name", "s", "y", "theta", "v_s", "v_y", "a", "b")
    return EllipseObstacle(**{k: entry[k] for k in keys if k in entry})


@cache
def scenarios() -> dict[str, ScenarioSpec]:
    """All shipped scenarios by name, read once from the package data."""
    text = resources.files("ga_drive_env").joinpath("data/scenarios.json").read_text()
    raw = json.loads(text)
    return {
        name: ScenarioSpec(
            name=name,
            description=entry["description"],
            v_refs=tuple(entry["v_refs"]),
            default_v_ref=entry["default_v_ref"],
            mus=tuple(entry["mus"]),
            start_s=entry["start_s"],
            obstacles=tuple(_obstacle(o) for o in entry["obstacles"]),
        )
        for name, entry in raw.items()
        if not name.startswith("_")
    }


SCENARIO_NAMES = ("lap", "friction", "parked", "traffic")


def get_scenario(name: str) -> ScenarioSpec:
    """The scenario called ``name``; ValueError naming the allowed values otherwise."""
    table = scenarios()
    if name not in table:
        raise ValueError(f"scenario must be one of {sorted(table)}, got {name!r}")
    return table[name]
