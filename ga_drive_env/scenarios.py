"""The paper's scenarios as data (``data/scenarios.json``), and their validation.

A scenario is one entry of that file: adding one there is all it takes. An entry marked
``"training_only": true`` (the obstacle course ``course``) can be built by name but is not
among the evaluation scenarios :data:`SCENARIO_NAMES`. Its keys are
:data:`SCENARIO_KEYS` (the optional ones :data:`OPTIONAL_SCENARIO_KEYS`); an obstacle's are
the fields of :class:`EllipseObstacle` plus ``why``, the reason for its placement. Any other
key raises, so a misspelt one cannot be dropped silently.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import MISSING, dataclass, fields
from functools import cache
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

from ga_drive_env.checks import check_bool
from ga_drive_env.friction import FrictionProfile
from ga_drive_env.obstacles import EllipseObstacle
from ga_drive_env.tracks.track import Track, is_urban_lap

if TYPE_CHECKING:
    from importlib.resources.abc import Traversable


@dataclass(frozen=True)
class ScenarioSpec:
    """One experiment of the paper (sec:res).

    Attributes:
        name: scenario name (the key of its entry: "lap", "parked", ...).
        description: one line on what it reproduces.
        v_refs: the paper's reference speeds for this experiment [m/s].
        default_v_ref: the env's v_ref when none is given [m/s].
        mus: the paper's plant friction values [-]; the first that equals 0.7, else the
            last, is the env's default.
        start_s: the ego's start abscissa [m].
        obstacles: obstacles at t = 0, in the curvilinear frame.
        paper_outcome: what the paper reports for this experiment (sec:res).
        paper_outcome_by_mu: (plant mu [-], outcome) pairs where the paper reports another
            outcome at that friction.
        figures: names of this scenario's own figures in the evaluation
            (``planners.evaluation.plots.SCENARIO_FIGURES``).
        friction: plant friction along the road when the env is given no ``mu``; None:
            ``default_mu`` everywhere.
        training_only: a layout for training the learned policy, not one of the paper's
            experiments: left out of :data:`SCENARIO_NAMES` (what ``--scenario all`` runs).
        sampled: the env draws the obstacles, friction and v_ref at each reset
            (:mod:`ga_drive_env.traffic`); left out of :data:`SCENARIO_NAMES`.
    """

    name: str
    description: str
    v_refs: tuple[float, ...]
    default_v_ref: float
    mus: tuple[float, ...]
    start_s: float
    obstacles: tuple[EllipseObstacle, ...]
    paper_outcome: str
    paper_outcome_by_mu: tuple[tuple[float, str], ...] = ()
    figures: tuple[str, ...] = ()
    friction: FrictionProfile | None = None
    training_only: bool = False
    sampled: bool = False

    def __post_init__(self) -> None:
        check_bool("ScenarioSpec", "training_only", self.training_only)
        check_bool("ScenarioSpec", "sampled", self.sampled)
        if not self.v_refs or min(self.v_refs) < 0:
            raise ValueError(f"ScenarioSpec.v_refs must be non-empty and >= 0, got {self.v_refs}")
        if not self.mus or min(self.mus) <= 0:
            raise ValueError(f"ScenarioSpec.mus must be non-empty and > 0, got {self.mus}")
        if not isinstance(self.paper_outcome, str) or not self.paper_outcome:
            raise ValueError(f"ScenarioSpec.paper_outcome of {self.name!r} must be a non-empty "
                             f"str, got {self.paper_outcome!r}")
        for mu, _ in self.paper_outcome_by_mu:
            if mu not in self.mus:
                raise ValueError(f"ScenarioSpec.paper_outcome_by_mu of {self.name!r}: mu {mu:g} "
                                 f"is not one of the scenario's mus {self.mus}")

    @property
    def default_mu(self) -> float:
        """Plant friction when none is given: dry road (0.7) if listed, else the last [-]."""
        return 0.7 if 0.7 in self.mus else self.mus[-1]

    def plant_friction(self, mu: float | FrictionProfile | None = None) -> FrictionProfile:
        """The plant's friction along the road for an env given ``mu``.

        A number is the friction away from the scenario's patches (everywhere on a scenario
        without patches); a :class:`FrictionProfile` replaces the scenario's altogether; None
        is the scenario's own profile, else ``default_mu`` everywhere.
        """
        if isinstance(mu, FrictionProfile):
            return mu
        profile = self.friction or FrictionProfile(base=self.default_mu)
        return profile if mu is None else dataclasses.replace(profile, base=float(mu))

    def urban_lap_layout(self, own_obstacles: bool = False, own_friction: bool = False
                         ) -> tuple[str, ...]:
        """What of this scenario is placed at abscissae of the urban lap (its ``s`` values).

        Its obstacles unless the env is given its own (``own_obstacles``), its friction
        patches unless it is given a friction profile (``own_friction``); empty: the scenario
        fits any track.
        """
        placed = []
        if self.obstacles and not own_obstacles:
            placed.append(f"{len(self.obstacles)} obstacle(s)")
        if self.friction is not None and self.friction.patches and not own_friction:
            placed.append(f"{len(self.friction.patches)} friction patch(es)")
        return tuple(placed)

    def paper_outcome_at(self, mu: float) -> str:
        """What the paper reports for this experiment at plant friction ``mu`` [-]."""
        return dict(self.paper_outcome_by_mu).get(round(mu, 3), self.paper_outcome)


REQUIRED_SCENARIO_KEYS = ("description", "paper_outcome", "v_refs", "default_v_ref", "mus",
                          "start_s", "obstacles")
"""Keys every scenario entry must have (its name is the entry's key)."""
OPTIONAL_SCENARIO_KEYS = ("paper_outcome_by_mu", "figures", "mu_profile", "training_only",
                          "sampled")
"""Keys a scenario entry may have: ``{"mu": outcome}`` overrides, per-scenario figure names,
a friction profile (``{"base": mu, "patches": [[s_start, s_end, mu], ...]}``), the
training-only mark and the sampled mark (bools)."""
SCENARIO_KEYS = REQUIRED_SCENARIO_KEYS + OPTIONAL_SCENARIO_KEYS
"""Every key allowed in a scenario entry."""
OBSTACLE_KEYS = (*(f.name for f in fields(EllipseObstacle)), "why")
"""Every key allowed in an obstacle entry: the obstacle's fields and the reason for it."""


def _check_keys(entry: dict, allowed: tuple[str, ...], required: tuple[str, ...],
                where: str) -> None:
    if not isinstance(entry, dict):
        raise ValueError(f"{where} must be a JSON object, got {entry!r}")
    for key in entry:
        if key not in allowed:
            raise ValueError(f"{where}: unknown key {key!r}; allowed keys: {', '.join(allowed)}")
    for key in required:
        if key not in entry:
            raise ValueError(f"{where}: missing key {key!r}")


def _obstacle(entry: dict, where: str) -> EllipseObstacle:
    required = tuple(f.name for f in fields(EllipseObstacle)
                     if f.default is MISSING and f.default_factory is MISSING)
    _check_keys(entry, OBSTACLE_KEYS, required, where)
    return EllipseObstacle(**{k: v for k, v in entry.items() if k != "why"})


def _scenario(name: str, entry: dict) -> ScenarioSpec:
    where = f"scenario {name!r}"
    _check_keys(entry, SCENARIO_KEYS, REQUIRED_SCENARIO_KEYS, where)
    return ScenarioSpec(
        name=name,
        description=entry["description"],
        v_refs=tuple(float(v) for v in entry["v_refs"]),
        default_v_ref=float(entry["default_v_ref"]),
        mus=tuple(float(mu) for mu in entry["mus"]),
        start_s=float(entry["start_s"]),
        obstacles=tuple(_obstacle(o, f"{where}, obstacle {i}")
                        for i, o in enumerate(entry["obstacles"])),
        paper_outcome=entry["paper_outcome"],
        paper_outcome_by_mu=tuple((float(mu), text) for mu, text
                                  in entry.get("paper_outcome_by_mu", {}).items()),
        figures=tuple(entry.get("figures", ())),
        friction=(FrictionProfile.from_data(entry["mu_profile"], f"{where}, mu_profile")
                  if "mu_profile" in entry else None),
        training_only=entry.get("training_only", False),
        sampled=entry.get("sampled", False),
    )


def load_scenarios(path: str | Path | Traversable) -> dict[str, ScenarioSpec]:
    """The scenarios of a JSON file, by name in file order; keys starting with ``_`` are notes.

    Raises:
        ValueError: an entry has an unknown or missing key (naming scenario and key), or a
            value that :class:`ScenarioSpec` or :class:`EllipseObstacle` rejects.
        TypeError: ``training_only`` is not a JSON bool.
    """
    text = (Path(path) if isinstance(path, str) else path).read_text()
    return {name: _scenario(name, entry) for name, entry in json.loads(text).items()
            if not name.startswith("_")}


@cache
def scenarios() -> dict[str, ScenarioSpec]:
    """All shipped scenarios by name, read once from the package data."""
    return load_scenarios(resources.files("ga_drive_env").joinpath("data/scenarios.json"))


SCENARIO_NAMES: tuple[str, ...] = tuple(name for name, spec in scenarios().items()
                                        if not (spec.training_only or spec.sampled))
"""The shipped evaluation scenarios' names, in the order of ``data/scenarios.json``."""
SAMPLED_SCENARIO_NAMES: tuple[str, ...] = tuple(name for name, spec in scenarios().items()
                                                if spec.sampled)
"""The scenarios drawn at each reset (``random``; :mod:`ga_drive_env.traffic`)."""
TRAINING_SCENARIO_NAMES: tuple[str, ...] = tuple(name for name, spec in scenarios().items()
                                                 if spec.training_only)
"""The shipped training-only scenarios' names (buildable by name, never evaluated)."""


def get_scenario(name: str) -> ScenarioSpec:
    """The scenario called ``name``; ValueError naming the allowed values otherwise."""
    table = scenarios()
    if name not in table:
        raise ValueError(f"scenario must be one of {sorted(table)}, got {name!r}")
    return table[name]


def any_track_scenarios() -> tuple[str, ...]:
    """Evaluation scenarios that fit any track: no obstacles and no friction patches."""
    return tuple(name for name in SCENARIO_NAMES if not get_scenario(name).urban_lap_layout())


def check_scenario_on_track(scenario: ScenarioSpec, track: Track, own_obstacles: bool = False,
                            own_friction: bool = False) -> None:
    """ValueError when ``scenario`` would put the urban lap's layout on another ``track``.

    A scenario's obstacles and friction patches are abscissae laid out for the urban lap
    (``data/scenarios.json``, each with its reason); on another road the same abscissae
    fall wherever they fall. So on a track other than the urban lap (:func:`is_urban_lap`),
    a scenario is allowed when it has neither (:func:`any_track_scenarios`) or when the
    caller places them (``own_obstacles``: ``obstacles=`` given; ``own_friction``: a
    ``FrictionProfile`` given as ``mu``).
    """
    placed = scenario.urban_lap_layout(own_obstacles, own_friction)
    if placed and not is_urban_lap(track):
        raise ValueError(
            f"EnvConfig.scenario {scenario.name!r} places its {' and '.join(placed)} at "
            f"abscissae laid out for the urban lap, not for the track {track.name!r}: on another "
            f"track the scenario must be one of {list(any_track_scenarios())} (no obstacles or "
            "friction patches), or obstacles= (and, for friction patches, a FrictionProfile as "
            f"mu=) must be given for that track; got scenario={scenario.name!r}")
