"""The ``info`` dict the env returns: the truth a model-based planner is allowed to use."""

from __future__ import annotations

from typing import TypedDict

import numpy as np

TERMINATION_REASONS = ("collision", "off_road", "loss_of_control")
TRUNCATION_REASONS = ("lap_complete", "time_limit")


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
