"""One env step as one kernel, over the env's state as named arrays (docs/design.md §5.9).

The env's state is three NamedTuples that kernels take whole:

* :class:`World`: what is on the road of each car (batch size N first): its obstacles, its
  ego-obstacle gaps and its road friction; every car of a batch drives its own scenario.
* :class:`Cars`: per-car arrays (batch size N first): states, inputs, scratch, clocks, the
  episode settings, and the step's outputs (observation, reward terms, cost, end, reward).
* :class:`EnvParams`: what every car shares: the road (track and centreline tables), the
  nominal vehicle, the cost and reward parameters and :class:`StepParams`.

:func:`env_step` is the whole step of car ``i`` after the action check: action to input rates,
the plant's control period (:func:`ga_drive_env.kernels.step.control_step`), the end of the
episode, the observation and the reward. The single env is these arrays with one car and calls
:func:`env_step` for car 0; :func:`batch_step` calls it for every car of a batch, in parallel,
so a car of the batch is the single env bit for bit.

End codes written by :func:`env_step` (``END_NAMES``): 0 running; 1-3 the terminations of
``control_step`` (collision, off road, loss of control); 4 lap complete and 5 time limit,
which truncate.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit, prange

from ga_drive_env.kernels.action import input_rates
from ga_drive_env.kernels.chs import TrackTable, width_offsets
from ga_drive_env.kernels.observation import build_observation
from ga_drive_env.kernels.obstacles import NO
from ga_drive_env.kernels.reward import NR, RewardKernelParams, reward_terms_at
from ga_drive_env.kernels.step import RUNNING, WORK_ROWS, control_step
from ga_drive_env.kernels.vehicle import VehicleKernelParams
from ga_drive_env.state import IX_DELTA, IX_S, IX_TAU, NU, NX

if TYPE_CHECKING:  # the shell's type, not imported at run time: kernels import kernels only
    from ga_drive_env.cost import CostKernelParams

LAP_COMPLETE, TIME_LIMIT = 4, 5
END_NAMES = (None, "collision", "off_road", "loss_of_control", "lap_complete", "time_limit")
"""``info["termination"]`` of each end code."""
TIME_EPS = 1e-9
"""Tolerance of the time-limit test [s] (time is a sum of periods)."""


class StepParams(NamedTuple):
    """The step's settings every car of an env shares, for kernels.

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


class EnvParams(NamedTuple):
    """What every car of an env shares: the road and the constant parameters.

    Attributes:
        track: track table.
        xy: (n, 2) world centreline sampled like ``track`` [m].
        vehicle: the nominal vehicle (each car's road friction replaces its ``mu``).
        cost: GA-MPC's weights of the paper's stage cost (``info["stage_cost"]``).
        reward: :class:`ga_drive_env.kernels.reward.RewardKernelParams`.
        step: :class:`StepParams`.
    """

    track: TrackTable
    xy: np.ndarray
    vehicle: VehicleKernelParams
    cost: CostKernelParams
    reward: RewardKernelParams
    step: StepParams


class World(NamedTuple):
    """What is on each car's road, batch size N first.

    Car i has the first ``n_obstacles[i]`` obstacle rows (the batched env pads the rest with
    NaN) and the first ``n_breaks[i]`` friction breakpoints.

    Attributes:
        obstacles_t0: (N, K, NO) each car's obstacles at t = 0 of its episode.
        obstacles: (N, K, NO) the obstacles now.
        gaps: (N, K) accurate ego-obstacle gaps now [m].
        n_obstacles: (N,) int64 obstacles of each car [-].
        mu_base: (N,) road friction away from the patches [-].
        mu_s: (N, B) friction breakpoints along the road [m] (see ``kernels/friction.py``).
        mu_values: (N, B) friction at the breakpoints [-].
        n_breaks: (N,) int64 breakpoints of each car (0: uniform friction) [-].
    """

    obstacles_t0: np.ndarray
    obstacles: np.ndarray
    gaps: np.ndarray
    n_obstacles: np.ndarray
    mu_base: np.ndarray
    mu_s: np.ndarray
    mu_values: np.ndarray
    n_breaks: np.ndarray


class Cars(NamedTuple):
    """Per-car arrays, batch size N first.

    Attributes:
        states: (N, NX) plant states, SI.
        inputs: (N, NU) input rates of the last step [rad/s, N m/s].
        works: (N, WORK_ROWS, NX) scratch of ``control_step``.
        times: (N,) time since the episode's reset [s].
        v_refs: (N,) reference speeds [m/s].
        start_s: (N,) abscissa where each episode started [m].
        time_limits: (N,) truncation times [s].
        observations: (N, observation size) float32 observations.
        terms: (N, NR) reward terms of the last step.
        step_costs: (N,) the paper's stage cost of the last step times the period [-].
        ends: (N,) int64 end codes of the last step (``END_NAMES``).
        rewards: (N,) rewards of the last step [-].
    """

    states: np.ndarray
    inputs: np.ndarray
    works: np.ndarray
    times: np.ndarray
    v_refs: np.ndarray
    start_s: np.ndarray
    time_limits: np.ndarray
    observations: np.ndarray
    terms: np.ndarray
    step_costs: np.ndarray
    ends: np.ndarray
    rewards: np.ndarray


def make_world(n_cars: int, n_obstacles: int, n_breaks: int) -> World:
    """A :class:`World` of ``n_cars`` with room for ``n_obstacles`` and ``n_breaks`` each.

    Obstacles and gaps start as NaN (the padding of cars with fewer); the counts as zero.
    """
    return World(obstacles_t0=np.full((n_cars, n_obstacles, NO), np.nan),
                 obstacles=np.full((n_cars, n_obstacles, NO), np.nan),
                 gaps=np.full((n_cars, n_obstacles), np.nan),
                 n_obstacles=np.zeros(n_cars, np.int64), mu_base=np.zeros(n_cars),
                 mu_s=np.zeros((n_cars, n_breaks)), mu_values=np.zeros((n_cars, n_breaks)),
                 n_breaks=np.zeros(n_cars, np.int64))


def make_cars(n_cars: int, observation_size: int) -> Cars:
    """:class:`Cars` of ``n_cars``, zeroed."""
    return Cars(states=np.zeros((n_cars, NX)), inputs=np.zeros((n_cars, NU)),
                works=np.zeros((n_cars, WORK_ROWS, NX)), times=np.zeros(n_cars),
                v_refs=np.zeros(n_cars), start_s=np.zeros(n_cars),
                time_limits=np.zeros(n_cars),
                observations=np.zeros((n_cars, observation_size), np.float32),
                terms=np.zeros((n_cars, NR)), step_costs=np.zeros(n_cars),
                ends=np.zeros(n_cars, np.int64), rewards=np.zeros(n_cars))


def car_rows(world: World, cars: Cars, i: int) -> tuple[World, Cars]:
    """Car ``i`` as a one-car world and cars: views, so writing them writes the batch."""
    one = slice(i, i + 1)
    return World(*(value[one] for value in world)), Cars(*(value[one] for value in cars))


@njit(cache=True)
def time_is_up(time: float, time_limit: float) -> bool:
    """The time-limit test of :func:`env_step`: the clock ``time`` [s] has reached the limit.

    The clock is a sum of periods, so the test allows ``TIME_EPS`` of rounding.
    """
    return time >= time_limit - TIME_EPS


@njit(cache=True)
def time_limit_steps(time_limit: float, period: float) -> int:
    """Control steps after which :func:`env_step` ends an episode on ``time_limit`` [s].

    The clock is summed as :func:`env_step` sums it (``period`` [s] added from 0 each step),
    so the count is exact whatever the rounding of the sum.
    """
    time = 0.0
    steps = 0
    while True:
        time += period
        steps += 1
        if time_is_up(time, time_limit):
            return steps


@njit(cache=True)
def env_step(i, a0, a1, world, cars, params):
    """One control period of car ``i``: writes its step outputs into ``cars``.

    Advances ``cars.times[i]`` by the period, writes the applied input rates, the state, the
    obstacles and gaps of ``world``, then ``observations[i]``, ``terms[i]``, ``step_costs[i]``
    (stage cost times period), ``ends[i]`` (end code) and ``rewards[i]``.

    Args:
        i: the car [-].
        a0: steering component of the normalised action [-].
        a1: torque component of the normalised action [-].
        world: :class:`World`.
        cars: :class:`Cars`.
        params: :class:`EnvParams`.
    """
    sp = params.step
    x = cars.states[i]
    u = cars.inputs[i]
    cars.times[i] += sp.period
    input_rates(a0, a1, sp.mode, x[IX_DELTA], x[IX_TAU], sp.period, params.vehicle, u)
    s_before = x[IX_S]
    step_cost, end = control_step(i, world, cars, params)
    if end == RUNNING:
        if x[IX_S] - cars.start_s[i] >= sp.lap_distance:
            end = LAP_COMPLETE
        elif time_is_up(cars.times[i], cars.time_limits[i]):
            end = TIME_LIMIT
    k = world.n_obstacles[i]
    gaps = world.gaps[i, :k]
    build_observation(x, cars.v_refs[i], world.obstacles[i, :k], params.track, params.vehicle,
                      sp.half_width, sp.preview_spacing, sp.n_preview,
                      sp.n_obstacles_observed, sp.obstacle_range, cars.observations[i])
    min_gap = np.inf
    for j in range(gaps.shape[0]):
        min_gap = min(min_gap, gaps[j])
    dw_left, dw_right = width_offsets(params.track, x[IX_S])
    cars.rewards[i] = reward_terms_at(
        params.reward, x[IX_S] - s_before, x, u, cars.v_refs[i], sp.period, min_gap,
        step_cost, RUNNING < end < LAP_COMPLETE, cars.terms[i], dw_left, dw_right)
    cars.step_costs[i] = step_cost
    cars.ends[i] = end


@njit(cache=True)
def batch_step(actions, active, world, cars, params):
    """:func:`env_step` for every active car of a batch, cars in parallel.

    Args:
        actions: (N, 2) normalised actions [-].
        active: (N,) bool; inactive cars are left untouched.
        world: :class:`World`.
        cars: :class:`Cars`.
        params: :class:`EnvParams`.
    """
    _step_cars(actions, active, world, cars, params.track, params.xy, params.vehicle,
               params.cost, params.reward, params.step)


# numba 0.6x's parallel loops cannot take a NamedTuple that holds NamedTuples ("scalar type
# ... given for non scalar argument"), nor build one in the loop body: the loop gets the
# parts of EnvParams and a called kernel puts them back together.
@njit(cache=True, parallel=True)
def _step_cars(actions, active, world, cars, track, xy, vehicle, cost, reward, step):
    """The parallel loop of :func:`batch_step` over ``EnvParams``' parts."""
    for i in prange(actions.shape[0]):
        if active[i]:
            _step_car(i, actions[i], world, cars, track, xy, vehicle, cost, reward, step)


@njit(cache=True)
def _step_car(i, action, world, cars, track, xy, vehicle, cost, reward, step):
    """:func:`env_step` of car ``i`` under ``action`` (2,) from ``EnvParams``' parts."""
    env_step(i, action[0], action[1], world, cars,
             EnvParams(track, xy, vehicle, cost, reward, step))
