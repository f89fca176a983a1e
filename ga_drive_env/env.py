"""UrbanLapEnv: orchestration of plant, obstacles, observation, reward and termination."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ga_drive_env.action import ACTION_MODES
from ga_drive_env.config import EnvConfig
from ga_drive_env.cost import CostWeights
from ga_drive_env.info import StepInfo
from ga_drive_env.kernels.chs import heading_curvature
from ga_drive_env.kernels.clearance import ego_clearances
from ga_drive_env.kernels.episode import END_NAMES, LAP_COMPLETE, StepParams, env_step
from ga_drive_env.kernels.obstacles import IO_S
from ga_drive_env.kernels.reward import NR
from ga_drive_env.kernels.step import make_work
from ga_drive_env.observation import build_observation, observation_space
from ga_drive_env.obstacles import as_array, check_on_track
from ga_drive_env.reward import terms_dict
from ga_drive_env.scenarios import get_scenario
from ga_drive_env.state import IX_PSI, IX_S, IX_TAU, IX_VX, IX_Y, NX
from ga_drive_env.tracks.track import load_track
from ga_drive_env.vehicle import VehicleParams, default_vehicle

CONTROL_PERIOD = 0.05
"""Controller period, 20 Hz [s] (paper sec:ref_numsim)."""
PLANT_STEP = 0.01
"""Plant integration step [s] (paper: 'Vehicle's Dynamic' at 0.01 s)."""

BEFORE_RESET = "before reset"
"""Marks an env that has not been reset yet (``step`` refuses to run)."""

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
    ``reward="shaped"`` (default): bounded per-step terms, each at most its weight in
    ``reward_weights`` (:class:`ga_drive_env.reward.RewardWeights`):

    | term     | per step                                                              |
    |----------|-----------------------------------------------------------------------|
    | progress | +1 for covering v_ref * dt along the road (clipped to [-1, 1])         |
    | speed    | -0.5 min(((V_x - v_ref) / v_ref)^2, 1)                                 |
    | lateral  | -0.2 min((y / b)^2, 1), and up to -1 more over the last quarter to b   |
    | obstacle | -0.3 (1 - gap / 1.5 m)^2 within 1.5 m of an obstacle                   |
    | comfort  | -0.05 ((u_1 / u_1max)^2 + (u_2 / u_2max)^2) / 2                        |
    | terminal | -30 on collision, leaving the road or losing control                   |

    (b the lateral bound b_yh or -b_yl on the ego's side; exact formulas in
    :mod:`ga_drive_env.kernels.reward`). ``reward="paper_cost"``: metres of progress minus
    ``paper_cost_scale`` times the paper's stage cost, and the terminal term. In both modes
    the paper's stage cost (eq:GA_cost1, GA-MPC's weights) is ``info["stage_cost"]`` and the
    terms are in ``info["reward_terms"]``.

    ## Starting state
    On the centreline at the scenario's start abscissa, heading along the road, at ``v_ref``,
    with the torque that balances drag. ``randomize=True`` perturbs start, offset, speed and
    obstacle placements from the seeded ``np_random``; ``v_ref_range`` draws v_ref.

    ## Episode end
    Terminated on ``collision`` (accurate ellipse gap < 0), ``off_road`` (|y| beyond half the
    road width) or ``loss_of_control`` (heading error > 90 deg, sideslip > 45 deg, or a
    non-finite plant state). Truncated on ``lap_complete`` (``laps`` driven) or ``time_limit``.
    ``info["termination"]`` says which. ``step`` after the end (or before the first
    ``reset``) raises RuntimeError; an obstacle overlapping the ego at reset raises ValueError.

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
        self.friction = self.scenario.plant_friction(self.config.mu)
        self.friction.check_on(self.track.length)
        self.mu = self.friction.base
        """Plant friction away from the friction patches [-]."""
        self._mu_s, self._mu_values = self.friction.breakpoints()
        self.nominal_vehicle: VehicleParams = default_vehicle()
        self._plant = dataclasses.replace(self.nominal_vehicle, mu=self.mu)
        obstacles = (self.scenario.obstacles if self.config.obstacles is None
                     else self.config.obstacles)
        # obstacles lie within the narrowest road: its narrowest side, on both sides
        narrowest = (self.track.road_width if self.track.constant_width else
                     2.0 * float(np.min(self.track.half_widths(self.track.s_knots))))
        check_on_track(obstacles, self.track.length, narrowest)
        self._obstacles_t0 = as_array(obstacles)
        self._obstacle_labels = [o.label for o in obstacles]
        self._ended: str | None = BEFORE_RESET  # why the episode ended; None while it runs
        self.dt = CONTROL_PERIOD
        self._table = self.track.table()
        self._xy = self.track.position(np.linspace(0.0, self.track.length,
                                                   self._table.theta.shape[0]))
        self._xy.setflags(write=False)
        bounds = (self.track.bound_low, self.track.bound_high)
        self._cost = CostWeights().kernel(self.nominal_vehicle, bounds)
        self._reward = self.config.reward_weights.kernel(
            self.config.reward, bounds, self.nominal_vehicle.ddelta_max,
            self.nominal_vehicle.dtau_max)
        self.time_limit = self._time_limit()

        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.observation_space = observation_space(self.config.n_preview,
                                                   self.config.n_obstacles_observed)
        self._state = np.zeros(NX)
        self._work = make_work()
        self._u = np.zeros(2)
        cfg = self.config
        self._step_params = StepParams(
            mode=ACTION_MODES.index(cfg.action_mode), plant_dt=PLANT_STEP,
            n_sub=int(round(CONTROL_PERIOD / PLANT_STEP)), period=CONTROL_PERIOD,
            half_width=0.5 * self.track.road_width, lap_distance=cfg.laps * self.track.length,
            ego_a=self.nominal_vehicle.semi_axes[0], ego_b=self.nominal_vehicle.semi_axes[1],
            preview_spacing=float(cfg.preview_spacing), n_preview=int(cfg.n_preview),
            n_obstacles_observed=int(cfg.n_obstacles_observed),
            obstacle_range=float(cfg.obstacle_range))
        self._terms = np.zeros(NR)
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
        """Start an episode; the same seed gives the same episode.

        ``options`` takes no keys (an unknown key raises ValueError rather than being
        ignored); the episode's settings are the env's options.
        """
        if options:
            raise ValueError(f"reset options are not supported, got {sorted(options)}; "
                             "set scenario, v_ref, mu, ... when making the env")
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
        if self._gaps.size and self._gaps.min() < 0.0:
            j = int(np.argmin(self._gaps))
            raise ValueError(f"obstacle {j} ({self._obstacle_labels[j]}) overlaps the ego at "
                             f"its start (s = {s0:.1f} m, gap {self._gaps[j]:.2f} m): move the "
                             "obstacle or the start")
        self._ended = None
        self._observe()
        self._terms[:] = 0.0
        info = self._info(None, terms_dict(self._terms), np.zeros(2), 0.0)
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
        if self._ended is not None:
            when = "before reset()" if self._ended == BEFORE_RESET else \
                f"after the episode ended ({self._ended})"
            raise RuntimeError(f"step() called {when}; call reset() first")
        self._time += self.dt
        self._steps += 1
        step_cost, end, reward = env_step(
            a0, a1, self._state, self._u, self._work, self._start_obstacles, self._time,
            self._obstacles, self._gaps, self.v_ref, self._start_s, self.time_limit,
            self._table, self._xy, self._plant.kernel(), self._mu_s, self._mu_values,
            self._cost, self._reward,
            self._step_params, self._obs, self._terms)
        reason = END_NAMES[end]
        self._ended = reason
        terminated = 0 < end < LAP_COMPLETE
        truncated = end >= LAP_COMPLETE
        if self.render_mode is not None:
            self._trail.append(self.track.to_global(self._state[IX_S], self._state[IX_Y]))
            if self.render_mode == "human":
                self.render()
        info = self._info(reason, terms_dict(self._terms), self._u, step_cost)
        return self._obs.copy(), float(reward), terminated, truncated, info

    # ------------------------------------------------------------------ pieces
    def _observe(self) -> None:
        sp = self._step_params
        build_observation(self._state, self.v_ref, self._obstacles, self._table,
                          self._plant.kernel(), sp.half_width, sp.preview_spacing, sp.n_preview,
                          sp.n_obstacles_observed, sp.obstacle_range, self._obs)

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
