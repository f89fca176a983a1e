"""One env step as one kernel, for one car (``UrbanLapEnv``) or N cars (the batched env).

:func:`env_step` is the whole step after the action check: action to input rates, the plant's
control period (:func:`ga_drive_env.kernels.step.control_step`), the end of the episode, the
observation and the reward. The single env calls it for its car; :func:`batch_step` calls the
same function for every car of a batch, in parallel, so a sub-env of the batch is the single
env bit for bit.

End codes returned by :func:`env_step` (``END_NAMES``): 0 running; 1-3 the terminations of
``control_step`` (collision, off road, loss of control); 4 lap complete and 5 time limit,
which truncate.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from ga_drive_env.kernels.action import input_rates
from ga_drive_env.kernels.chs import width_offsets
from ga_drive_env.kernels.observation import build_observation
from ga_drive_env.kernels.reward import reward_terms_at
from ga_drive_env.kernels.step import RUNNING, control_step
from ga_drive_env.kernels.vehicle import with_friction
from ga_drive_env.state import IX_DELTA, IX_S, IX_TAU

LAP_COMPLETE, TIME_LIMIT = 4, 5
END_NAMES = (None, "collision", "off_road", "loss_of_control", "lap_complete", "time_limit")
"""``info["termination"]`` of each end code."""
TIME_EPS = 1e-9
"""Tolerance of the time-limit test [s] (time is a sum of periods)."""


class StepParams(NamedTuple):
    """What every car of an env shares, for kernels.

    Attributes:
        mode: action mode code (``MODE_RATE`` or ``MODE_ABSOLUTE``).
        plant_dt: plant RK4 step [s].
        n_sub: plant steps per control period [-].
        period: control period [s].
        half_width: half the nominal road width [m]; the track table widens it along s.
        lap_distance: progress that completes the episode, laps times the lap length [m].
        ego_a: ego semi-axis along its heading [m].
        ego_b: ego semi-axis across [m].
        preview_spacing: curvature preview step of the observation [m].
        n_preview: curvature preview points [-].
        n_obstacles_observed: obstacle blocks of the observation [-].
        obstacle_range: obstacles farther along the road are not observed [m].
    """

    mode: int
    plant_dt: float
    n_sub: int
    period: float
    half_width: float
    lap_distance: float
    ego_a: float
    ego_b: float
    preview_spacing: float
    n_preview: int
    n_obstacles_observed: int
    obstacle_range: float


@njit(cache=True)
def env_step(a0, a1, x, u, work, obstacles_t0, time, obstacles, gaps, v_ref, start_s,
             time_limit, track, xy, p, mu_s, mu_values, cost, reward, sp, obs, terms):
    """One control period of one car; returns ``(stage cost * period, end code, reward)``.

    Args:
        a0: steering component of the normalised action [-].
        a1: torque component of the normalised action [-].
        x: (NX,) plant state, advanced in place.
        u: (NU,) written with the applied input rates [rad/s, N m/s].
        work: (6, NX) scratch of ``control_step``.
        obstacles_t0: (K, NO) the episode's obstacles at t = 0.
        time: time at the end of this period [s].
        obstacles: (K, NO) written with the obstacles at ``time``.
        gaps: (K,) written with the accurate gaps [m].
        v_ref: reference speed [m/s].
        start_s: abscissa where the episode started [m].
        time_limit: truncation time [s].
        track: track table.
        xy: (n, 2) world centreline table.
        p: plant vehicle kernel parameters (true friction away from patches).
        mu_s: (B,) friction breakpoints along the road [m] (empty: uniform friction).
        mu_values: (B,) friction at the breakpoints [-].
        cost: cost kernel parameters (GA-MPC's weights) of the paper's stage cost.
        reward: :class:`ga_drive_env.kernels.reward.RewardKernelParams`.
        sp: :class:`StepParams`.
        obs: (observation size,) float32, written with the observation.
        terms: (NR,) written with the reward terms.
    """
    input_rates(a0, a1, sp.mode, x[IX_DELTA], x[IX_TAU], sp.period, p, u)
    s_before = x[IX_S]
    step_cost, end = control_step(x, u, sp.plant_dt, sp.n_sub, track, p, work, obstacles_t0,
                                  time, obstacles, xy, sp.ego_a, sp.ego_b, gaps, cost, v_ref,
                                  sp.period, sp.half_width, mu_s, mu_values)
    if end == RUNNING:
        if x[IX_S] - start_s >= sp.lap_distance:
            end = LAP_COMPLETE
        elif time >= time_limit - TIME_EPS:
            end = TIME_LIMIT
    build_observation(x, v_ref, obstacles, track, p, sp.half_width, sp.preview_spacing,
                      sp.n_preview, sp.n_obstacles_observed, sp.obstacle_range, obs)
    min_gap = np.inf
    for j in range(gaps.shape[0]):
        min_gap = min(min_gap, gaps[j])
    dw_left, dw_right = width_offsets(track, x[IX_S])
    total = reward_terms_at(reward, x[IX_S] - s_before, x, u, v_ref, sp.period, min_gap,
                            step_cost, RUNNING < end < LAP_COMPLETE, terms, dw_left, dw_right)
    return step_cost, end, total


@njit(cache=True, parallel=True)
def batch_step(actions, active, states, inputs, works, obstacles_t0, n_obstacles, times,
               obstacles, gaps, v_refs, start_s, time_limits, mus, mu_s, mu_values, n_breaks,
               track, xy, p, cost, reward, sp, obs, terms, step_costs, ends, rewards):
    """:func:`env_step` for every active car of a batch, cars in parallel.

    Per-car arrays have the batch size N first; obstacle arrays are padded to the largest K
    and car i uses its first ``n_obstacles[i]`` rows. ``times`` advance by one period for the
    active cars; inactive cars are left untouched. ``p`` is the nominal vehicle, each car
    driving on its own friction ``mus[i]`` with its own patches (the first ``n_breaks[i]``
    entries of ``mu_s[i]``, ``mu_values[i]``). Outputs: ``obs``, ``terms``, ``step_costs``,
    ``ends`` and ``rewards`` (see :func:`env_step`).
    """
    for i in prange(actions.shape[0]):
        if not active[i]:
            continue
        k = n_obstacles[i]
        b = n_breaks[i]
        times[i] += sp.period
        step_costs[i], ends[i], rewards[i] = env_step(
            actions[i, 0], actions[i, 1], states[i], inputs[i], works[i], obstacles_t0[i, :k],
            times[i], obstacles[i, :k], gaps[i, :k], v_refs[i], start_s[i], time_limits[i],
            track, xy, with_friction(p, mus[i]), mu_s[i, :b], mu_values[i, :b], cost, reward,
            sp, obs[i], terms[i])
