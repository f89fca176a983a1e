"""The ``info`` dict the env returns: the truth a model-based planner is allowed to use.

:func:`info_of` is the one place the keys are written, from the env's state arrays
(:mod:`ga_drive_env.kernels.episode`): for one car (the single env's ``info``) or for every
car of a batch (the batched env's, arrays with the batch axis first).
"""

from __future__ import annotations

from typing import TypedDict

import numpy as np

from ga_drive_env.kernels.reward import REWARD_TERM_NAMES
from ga_drive_env.state import IX_S

TERMINATION_REASONS = ("collision", "off_road", "loss_of_control")
TRUNCATION_REASONS = ("lap_complete", "time_limit")
OBSTACLE_KEYS = ("obstacles", "clearances")
"""Keys whose arrays have an obstacle axis (padded with NaN in the batched info)."""


class StepInfo(TypedDict):
    """Per-step ``info`` of ``GaDrive/UrbanLap-v0``.

    Keys:
        state: (NX,) plant state, SI, layout of :mod:`ga_drive_env.state`; ``s`` is not wrapped
            (it counts from the episode's start abscissa and grows lap after lap).
        obstacles: (K, 7) measured obstacles ``[s, y, theta, V_s, V_y, a, b]``: abscissa in
            [0, L) [m], lateral offset [m], heading relative to the road [rad], speeds along
            and across the road [m/s], semi-axes along and across their heading [m].
        v_ref: reference speed [m/s].
        time: time since reset [s].
        progress: distance travelled along the centreline since reset [m].
        min_clearance: accurate smallest ego-obstacle gap now, inf without obstacles [m].
        clearances: (K,) accurate gap to each obstacle now, negative on overlap [m].
        input: (NU,) input rates applied during the last step [rad/s, N m/s] (zeros at reset).
        stage_cost: the paper's stage cost of the last step times the control period, with
            GA-MPC's weights (the evaluation's closed-loop cost sums it) [-].
        termination: why the episode ended (one of TERMINATION_REASONS or TRUNCATION_REASONS),
            or None while it runs.
        reward_terms: the named reward terms of this step [-].
    """

    state: np.ndarray
    obstacles: np.ndarray
    v_ref: float
    time: float
    progress: float
    min_clearance: float
    clearances: np.ndarray
    input: np.ndarray
    stage_cost: float
    termination: str | None
    reward_terms: dict[str, float]


def info_of(world, cars, rows: int | slice, termination) -> StepInfo | dict:
    """The info of cars ``rows`` of ``world`` and ``cars`` (copies, not views).

    Args:
        world: :class:`~ga_drive_env.kernels.episode.World`.
        cars: :class:`~ga_drive_env.kernels.episode.Cars`.
        rows: a car index (a :class:`StepInfo` of that car's own obstacles, numbers as
            floats) or ``slice(None)`` (every key an array with the batch axis first,
            obstacle axes as padded in ``world``, ``reward_terms`` a dict of arrays).
        termination: the reason of car ``rows``, or an object array of every car's.
    """
    one = not isinstance(rows, slice)
    k = slice(0, int(world.n_obstacles[rows])) if one else slice(None)
    number = float if one else np.copy
    gaps = world.gaps[rows, k]
    return StepInfo(
        state=cars.states[rows].copy(),
        obstacles=world.obstacles[rows, k].copy(),
        v_ref=number(cars.v_refs[rows]),
        time=number(cars.times[rows]),
        progress=number(cars.states[rows, IX_S] - cars.start_s[rows]),
        # fmin: the NaN padding leaves each car's minimum over its own obstacles
        min_clearance=number(np.fmin.reduce(gaps, axis=-1, initial=np.inf)),
        clearances=gaps.copy(),
        input=cars.inputs[rows].copy(),
        stage_cost=number(cars.step_costs[rows]),
        termination=termination if one else termination.copy(),
        reward_terms={name: number(cars.terms[rows, j])
                      for j, name in enumerate(REWARD_TERM_NAMES)},
    )


def info_row(batched: dict, i: int) -> StepInfo:
    """Car ``i``'s :class:`StepInfo` from a batched info (with its ``n_obstacles`` key)."""
    k = int(batched["n_obstacles"][i])
    row = {}
    for key in StepInfo.__annotations__:
        value = batched[key]
        if isinstance(value, dict):
            row[key] = {name: float(v[i]) for name, v in value.items()}
        elif value.dtype == object:
            row[key] = value[i]
        elif value.ndim == 1:
            row[key] = float(value[i])
        else:
            row[key] = value[i, :k].copy() if key in OBSTACLE_KEYS else value[i].copy()
    return StepInfo(**row)
