"""UrbanLapEnv: orchestration of plant, obstacles, observation, reward and termination."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ga_drive_env.action import MODE_ABSOLUTE, MODE_RATE, input_rates
from ga_drive_env.config import EnvConfig
from ga_drive_env.info import StepInfo
from ga_drive_env.kernels.chs import heading_curvature
from ga_drive_env.kernels.clearance import ego_clearances
from ga_drive_env.kernels.obstacles import IO_S
from ga_drive_env.kernels.step import STATUS_NAMES, control_step, make_work
from ga_drive_env.observation import build_observation, observation_space
from ga_drive_env.obstacles import as_array, check_on_track
from ga_drive_env.reward import RewardModel
from ga_drive_env.scenarios import get_scenario
from ga_drive_env.state import IX_DELTA, IX_PSI, IX_S, IX_TAU, IX_VX, IX_Y, NX
from ga_drive_env.tracks.track import load_track
from ga_drive_env.vehicle import VehicleParams, default_vehicle

CONTROL_PERIOD = 0.05
"""Controller period, 20 Hz [s] (paper sec:ref_numsim)."""
PLANT_STEP = 0.01
"""Plant integration step [s] (paper: 'Vehicle's Dynamic' at 0.01 s)."""


class UrbanLapEnv(gym.Env):
    """Closed urban lap with a Pacejka single-track car (Arrigoni et al.'s test scene).

    ## Action space
    ``Box(-1, 1, (2,), float32)``, held for one 0.05 s control period (5 plant steps of 0.01 s).

    | index | ``action_mode="rate"`` (default)     | ``action_mode="absolute"``              |
    |-------|--------------------------------------|-----------------------------------------|
    | 0     | d(delta)/dt, +-1 = +-1.0 rad/s        | delta target, +-1 = +-0.5 rad           |
    | 1     | d(tau)/dt, +-1 = +-5000 N m/s         | tau target, -1..1 = -1200..600 N m      |

    Absolute targets are tracked through the same rate limits. A non-finite action raises.

    ## Observation space
    ``Box(-10, 10, (10 + n_preview + 7 n_obstacles_observed,), float32)``: normalised Frenet
    state, speed error, curvature preview and the nearest obstacles (see
    :mod:`ga_drive_env.observation`). The truth a planner may use is in ``info``
    (:class:`ga_drive_env.info.StepInfo`).

    ## Reward
    ``progress_weight * ds - cost_scale * L_stage * dt`` with the paper's stage cost (eq:GA_cost1
    terms, the same weights as GA-MPC's), minus ``terminal_penalty`` on termination. The terms
    are in ``info["reward_terms"]``.

    ## Starting state
    On the centreline at the scenario's start abscissa, heading along the road, at ``v_ref``,
    with the torque that balances drag. ``randomize=True`` perturbs start, offset, speed and
    obstacle placements from the seeded ``np_random``; ``v_ref_range`` draws v_ref.

    ## Episode end
    Terminated on ``collision`` (accurate ellipse gap < 0), ``off_road`` (|y| beyond half the
    road width) or ``loss_of_control`` (heading error > 90 deg, sideslip > 45 deg, or a
    non-finite plant state). Truncated on ``lap_complete`` (``laps`` driven) or ``time_limit``.
    ``info["termination"]`` says which.

    ## Arguments
    ``render_mode`` ("rgb_array" or "human") and every field of
    :class:`ga_drive_env.config.EnvConfig` as a keyword.

    ## Version history
    * v0: initial release.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(self, render_mode: str | None = None, **options: Any) -> None:
        field_names = {f.name for f in dataclasses.fields(EnvConfig)}
        unknown = sorted(set(options) - field_names)
        if unknown:
            raise ValueError(f"unknown option(s) {unknown}; allowed: {sorted(field_names)}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or "
                             f"None, got {render_mode!r}")
        self.config = EnvConfig(**options)
        self.render_mode = render_mode
        self.scenario = get_scenario(self.config.scenario)
        self.track = load_track(self.config.track)
        self.v_ref = (self.scenario.default_v_ref if self.config.v_ref is None
                      else float(self.config.v_ref))
        self.mu = self.scenario.default_mu if self.config.mu is None else float(self.config.mu)
        self.nominal_vehicle: VehicleParams = default_vehicle()
        self._plant = dataclasses.replace(self.nominal_vehicle, mu=self.mu)
        obstacles = (self.scenario.obstacles if self.config.obstacles is None
                     else self.config.obstacles)
        check_on_track(obstacles, self.track.length, self.track.road_width)
        self._obstacles_t0 = as_array(obstacles)
        self.dt = CONTROL_PERIOD
        self._table = self.track.table()
        self._xy = self.track.position(np.linspace(0.0, self.track.length,
                                                   self._table.theta.shape[0]))
        self._xy.setflags(write=False)
        self._reward = RewardModel(self.config, self.nominal_vehicle, self.track)
        self.time_limit = self._time_limit()

        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.observation_space = observation_space(self.config.n_preview,
                                                   self.config.n_obstacles_observed)
        self._state = np.zeros(NX)
        self._work = make_work()
        self._u = np.zeros(2)
        self._mode = MODE_RATE if self.config.action_mode == "rate" else MODE_ABSOLUTE
        self._n_sub = int(round(CONTROL_PERIOD / PLANT_STEP))
        self._obstacles = self._obstacles_t0.copy()
        self._start_obstacles = self._obstacles_t0.copy()
        self._gaps = np.empty(len(obstacles))
        self._obs = np.zeros(self.observation_space.shape, dtype=np.float32)
        self._start_s = 0.0
        self._time = 0.0
        self._steps = 0
        self._plan_overlay: np.ndarray | None = None
        self._trail: list[tuple[float, float]] = []
        self._renderer = None

    def _time_limit(self) -> float:
        """The configured time limit, else twice the lap time at v_ref plus 30 s [s]."""
        if self.config.time_limit is not None:
            return self.config.time_limit
        return 2.0 * self.config.laps * self.track.length / max(self.v_ref, 1.0) + 30.0

    # ------------------------------------------------------------------ episode
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode; the same seed gives the same episode."""
        super().reset(seed=seed)
        rng = self.np_random
        if self.config.v_ref_range is not None:
            self.v_ref = float(rng.uniform(*self.config.v_ref_range))
            self.time_limit = self._time_limit()
        s0 = self.scenario.start_s
        y0 = 0.0
        v0 = self.v_ref
        self._start_obstacles = self._obstacles_t0.copy()
        if self.config.randomize:
            s0 = float(rng.uniform(0.0, self.track.length))
            y0 = float(rng.uniform(-0.5, 0.5))
            v0 = float(self.v_ref * rng.uniform(0.8, 1.2))
            # obstacles keep their spacing to the ego start, jittered by +-10 m
            shift = s0 - self.scenario.start_s + rng.uniform(-10.0, 10.0, len(self._gaps))
            self._start_obstacles[:, IO_S] = (self._start_obstacles[:, IO_S] + shift) \
                % self.track.length
        theta_c, _ = heading_curvature(self._table, s0)
        self._state[:] = 0.0
        self._state[IX_S] = s0
        self._state[IX_Y] = y0
        self._state[IX_PSI] = theta_c
        self._state[IX_VX] = v0
        self._state[IX_TAU] = self._plant.drag_torque(v0)
        self._start_s = s0
        self._time = 0.0
        self._steps = 0
        self._obstacles[:] = self._start_obstacles
        self._plan_overlay = None
        self._trail = []
        ego_clearances(self._state, self._obstacles, self._xy, self._table,
                       *self.nominal_vehicle.semi_axes, self._gaps)
        self._observe()
        info = self._info(None, {}, np.zeros(2), 0.0)
        if self.render_mode == "human":
            self.render()
        return self._obs.copy(), info

    def step(self, action):
        """Apply one 20 Hz action: five 0.01 s RK4 plant steps, then move the obstacles."""
        a = np.asarray(action)
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,), got {a.shape}")
        a0, a1 = float(a[0]), float(a[1])
        if not (math.isfinite(a0) and math.isfinite(a1)):
            raise ValueError(f"action must be finite, got {[a0, a1]}")
        x = self._state
        plant = self._plant.kernel()
        input_rates(a0, a1, self._mode, x[IX_DELTA], x[IX_TAU], self.dt, plant, self._u)
        s_before = x[IX_S]
        self._time += self.dt
        self._steps += 1
        step_cost, status = control_step(
            x, self._u, PLANT_STEP, self._n_sub, self._table, plant, self._work,
            self._start_obstacles, self._time, self._obstacles, self._xy,
            *self.nominal_vehicle.semi_axes, self._gaps, self._reward.cost, self.v_ref,
            self.dt, 0.5 * self.track.road_width)
        self._observe()
        reason = STATUS_NAMES[status]
        terminated = reason is not None
        truncated = False
        if not terminated:
            if x[IX_S] - self._start_s >= self.config.laps * self.track.length:
                reason, truncated = "lap_complete", True
            elif self._time >= self.time_limit - 1e-9:
                reason, truncated = "time_limit", True
        terms = self._reward.terms(float(x[IX_S] - s_before), step_cost, terminated)
        reward = terms["progress"] + terms["cost"] + terms["terminal"]
        if self.render_mode is not None:
            self._trail.append(self.track.to_global(x[IX_S], x[IX_Y]))
            if self.render_mode == "human":
                self.render()
        info = self._info(reason, terms, self._u, step_cost)
        return self._obs.copy(), reward, terminated, truncated, info

    # ------------------------------------------------------------------ pieces
    def _observe(self) -> None:
        cfg = self.config
        build_observation(self._state, self.v_ref, self._obstacles, self._table,
                          self._plant.kernel(), 0.5 * self.track.road_width,
                          cfg.preview_spacing, cfg.n_preview, cfg.n_obstacles_observed,
                          cfg.obstacle_range, self._obs)

    def _info(self, reason: str | None, terms: dict[str, float], u: np.ndarray,
              stage_cost: float) -> StepInfo:
        return StepInfo(
            state=self._state.copy(),
            obstacles=self._obstacles.copy(),
            v_ref=self.v_ref,
            time=self._time,
            progress=float(self._state[IX_S] - self._start_s),
            min_clearance=float(self._gaps.min()) if self._gaps.size else math.inf,
            clearances=self._gaps.copy(),
            input=np.array(u, dtype=np.float64),
            stage_cost=float(stage_cost),
            termination=reason,
            reward_terms=terms,
        )

    # ------------------------------------------------------------------ drawing
    def show_plan(self, states: np.ndarray | None) -> None:
        """Draw these predicted states (N+1, NX) as the planned horizon in the next frame."""
        self._plan_overlay = None if states is None else np.array(states, dtype=np.float64)

    def render(self):
        """Top view around the ego: road edges, ego and obstacle ellipses, trail and plan."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to make")
            return None
        from ga_drive_env.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.track, human=self.render_mode == "human")
        frame = self._renderer.draw(
            state=self._state, obstacles=self._obstacles, vehicle=self.nominal_vehicle,
            trail=self._trail, plan=self._plan_overlay, time=self._time, v_ref=self.v_ref)
        return frame if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
