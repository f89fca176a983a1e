"""UrbanLapEnv: orchestration of plant, obstacles, observation, reward and termination."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec

from ga_drive_env.action import ACTION_MODES
from ga_drive_env.config import EnvConfig
from ga_drive_env.cost import CostWeights
from ga_drive_env.friction import FrictionProfile, write_friction
from ga_drive_env.info import info_of
from ga_drive_env.kernels.chs import heading_curvature
from ga_drive_env.kernels.clearance import ego_clearances
from ga_drive_env.kernels.episode import (
    END_NAMES,
    LAP_COMPLETE,
    Cars,
    EnvParams,
    StepParams,
    World,
    env_step,
    make_cars,
    make_world,
    time_limit_steps,
)
from ga_drive_env.kernels.obstacles import IO_S
from ga_drive_env.observation import build_observation, observation_space
from ga_drive_env.obstacles import EllipseObstacle, as_array, check_on_track
from ga_drive_env.scenarios import (
    SAMPLED_SCENARIO_NAMES,
    check_scenario_on_track,
    get_scenario,
)
from ga_drive_env.state import IX_PSI, IX_S, IX_TAU, IX_VX, IX_Y
from ga_drive_env.tracks.track import load_track
from ga_drive_env.traffic import TrafficConfig, sample_layout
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
    ``scenario="random"`` draws the obstacles (parked, slow and oncoming cars), a friction
    patch and v_ref from the seeded ``np_random`` at each reset, on the route the episode
    drives (:mod:`ga_drive_env.traffic`, settings ``traffic``).

    ## Episode end
    Terminated on ``collision`` (accurate ellipse gap < 0), ``off_road`` (|y| beyond half the
    road width) or ``loss_of_control`` (heading error > 90 deg, sideslip > 45 deg, or a
    non-finite plant state). Truncated on ``lap_complete`` (``laps``, or ``distance``,
    driven) or ``time_limit``.
    ``info["termination"]`` says which. ``step`` after the end (or before the first
    ``reset``) raises RuntimeError; an obstacle overlapping the ego at reset raises ValueError.
    The time limit is the env's own (no ``TimeLimit`` wrapper: it is seconds that depend on
    the options); ``env.spec.max_episode_steps`` is it in steps (see :attr:`spec`).

    ## Arguments
    ``render_mode`` ("rgb_array" or "human") and every field of
    :class:`ga_drive_env.config.EnvConfig` as a keyword.

    ## Version history
    * v0: initial release.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}
    _spec: EnvSpec | None = None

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
        check_scenario_on_track(self.scenario, self.track,
                                own_obstacles=self.config.obstacles is not None,
                                own_friction=isinstance(self.config.mu, FrictionProfile))
        self.v_ref = (self.scenario.default_v_ref if self.config.v_ref is None
                      else float(self.config.v_ref))
        self.friction = self.scenario.plant_friction(self.config.mu)
        """The plant's road friction (planners never see it)."""
        self.friction.check_on(self.track.length)
        self.nominal_vehicle: VehicleParams = default_vehicle()
        self.route_length = (self.config.laps * self.track.length
                             if self.config.distance is None else float(self.config.distance))
        """Distance the episode drives before it completes [m] (``distance`` or ``laps``)."""
        self.traffic: TrafficConfig | None = self._traffic()
        """What a sampled scenario draws at each reset; None on a fixed scenario."""
        obstacles = (self.scenario.obstacles if self.config.obstacles is None
                     else self.config.obstacles)
        # obstacles lie within the narrowest road: its narrowest side, on both sides
        narrowest = (self.track.road_width if self.track.constant_width else
                     2.0 * float(np.min(self.track.half_widths(self.track.s_knots))))
        check_on_track(obstacles, self.track.length, narrowest)
        self.obstacles: tuple[EllipseObstacle, ...] = tuple(obstacles)
        """The episode's obstacles at t = 0 (a sampled scenario's: drawn at each reset)."""
        self._scenario_obstacles = as_array(obstacles)
        self._scenario_obstacles.setflags(write=False)
        self._ended: str | None = BEFORE_RESET  # why the episode ended; None while it runs
        self.dt = CONTROL_PERIOD
        table = self.track.table()
        xy = self.track.position(np.linspace(0.0, self.track.length, table.theta.shape[0]))
        xy.setflags(write=False)
        bounds = (self.track.bound_low, self.track.bound_high)
        cfg = self.config
        self.time_limit = self._time_limit(self.v_ref)
        """This episode's time limit [s] (:meth:`_time_limit`)."""
        # v_ref_range (or traffic) draws v_ref per episode: the longest limit is the slowest's
        slowest = self.v_ref if cfg.v_ref_range is None else float(cfg.v_ref_range[0])
        if self.traffic is not None and cfg.v_ref is None:
            slowest = float(self.traffic.v_ref[0])
        self.max_episode_steps = int(time_limit_steps(self._time_limit(slowest), CONTROL_PERIOD))
        """The most control steps an episode lasts: its time limit in steps (with
        ``v_ref_range``, the longest); ``env.spec.max_episode_steps`` reports it."""

        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.observation_space = observation_space(cfg.n_preview, cfg.n_obstacles_observed)
        self.params = EnvParams(
            track=table, xy=xy, vehicle=self.nominal_vehicle.kernel(),
            cost=CostWeights().kernel(self.nominal_vehicle, bounds),
            reward=cfg.reward_weights.kernel(cfg.reward, bounds, self.nominal_vehicle.ddelta_max,
                                             self.nominal_vehicle.dtau_max),
            step=StepParams(
                mode=ACTION_MODES.index(cfg.action_mode), plant_dt=PLANT_STEP,
                n_sub=int(round(CONTROL_PERIOD / PLANT_STEP)), period=CONTROL_PERIOD,
                half_width=0.5 * self.track.road_width,
                lap_distance=self.route_length,
                ego_a=self.nominal_vehicle.semi_axes[0], ego_b=self.nominal_vehicle.semi_axes[1],
                preview_spacing=float(cfg.preview_spacing), n_preview=int(cfg.n_preview),
                n_obstacles_observed=int(cfg.n_obstacles_observed),
                obstacle_range=float(cfg.obstacle_range)))
        """The road and the constant parameters for kernels
        (:class:`~ga_drive_env.kernels.episode.EnvParams`)."""
        room = (len(obstacles), self.friction.breakpoints()[0].shape[0])
        if self.traffic is not None:  # room for the largest layout and its patch
            room = (self.traffic.max_obstacles,
                    room[1] if isinstance(cfg.mu, FrictionProfile) else 4)
        self.world: World = make_world(1, *room)
        """This env's obstacles and road friction as one car's kernel arrays."""
        self.cars: Cars = make_cars(1, self.observation_space.shape[0])
        """This env's car as kernel arrays (one car)."""
        self.world.n_obstacles[0] = len(obstacles)
        write_friction(self.friction, self.world, 0)
        self._plan_overlay: np.ndarray | None = None
        self._trail: list[tuple[float, float]] = []
        self._renderer = None

    def _traffic(self) -> TrafficConfig | None:
        """The sampled scenario's settings, checked against the other options; None if fixed."""
        cfg = self.config
        if not self.scenario.sampled:
            if cfg.traffic is not None:
                raise ValueError(f"EnvConfig.traffic only applies to the sampled scenarios "
                                 f"{list(SAMPLED_SCENARIO_NAMES)}, got scenario="
                                 f"{cfg.scenario!r}")
            return None
        for name in ("obstacles", "v_ref_range"):
            if getattr(cfg, name) is not None:
                raise ValueError(f"EnvConfig.{name} does not apply to scenario "
                                 f"{cfg.scenario!r}, which draws its obstacles and v_ref at "
                                 f"each reset (set EnvConfig.traffic instead), got "
                                 f"{name}={getattr(cfg, name)!r}")
        if cfg.randomize:
            raise ValueError(f"EnvConfig.randomize does not apply to scenario "
                             f"{cfg.scenario!r}, which is drawn at each reset; got True")
        traffic = cfg.traffic or TrafficConfig()
        if not traffic.min_route <= self.route_length <= self.track.length:
            name, value = (("laps", cfg.laps) if cfg.distance is None else
                           ("distance", cfg.distance))
            raise ValueError(f"EnvConfig.{name} must give a route in [{traffic.min_route:g}, "
                             f"{self.track.length:.1f}] m (at most one lap of "
                             f"{self.track.name!r}) on scenario {cfg.scenario!r}, got "
                             f"{name}={value!r} ({self.route_length:.1f} m)")
        return traffic

    def _draw_layout(self, rng: np.random.Generator) -> None:
        """Draw this episode's obstacles, friction and v_ref into this env's rows."""
        cfg = self.config
        own_friction = isinstance(cfg.mu, FrictionProfile)
        layout = sample_layout(self.track, self.traffic, self.route_length, rng,
                               *self.nominal_vehicle.semi_axes, v_ref=cfg.v_ref,
                               base_mu=self.scenario.plant_friction(cfg.mu).base)
        self.v_ref = layout.v_ref
        self.time_limit = self._time_limit(self.v_ref)
        self.obstacles = layout.obstacles
        self._scenario_obstacles = as_array(layout.obstacles)
        self._scenario_obstacles.setflags(write=False)
        if not own_friction:
            self.friction = layout.friction
        self.world.n_obstacles[0] = len(layout.obstacles)
        write_friction(self.friction, self.world, 0)

    @property
    def obstacle_names(self) -> tuple[str, ...]:
        """Names of this episode's obstacles, in the column order of ``info["obstacles"]``."""
        return tuple(o.name for o in self.obstacles)

    @property
    def mu(self) -> float:
        """Plant friction away from the friction patches [-]."""
        return self.friction.base

    def attach(self, world: World, cars: Cars) -> None:
        """Keep this env's car in ``world`` and ``cars``, one-car views of a batch's arrays.

        The batched env gives each sub-env its rows (``kernels.episode.car_rows``), so a
        reset writes the batch in place. The rows must have room for this env's obstacles and
        friction breakpoints; its obstacle count and friction are written into them.
        """
        world.n_obstacles[0] = self.world.n_obstacles[0]
        write_friction(self.friction, world, 0)
        self.world, self.cars = world, cars

    def _time_limit(self, v_ref: float) -> float:
        """The configured time limit, else twice the lap time at ``v_ref`` [m/s] plus 30 s [s]."""
        if self.config.time_limit is not None:
            return self.config.time_limit
        return 2.0 * self.route_length / max(v_ref, 1.0) + 30.0

    @property
    def spec(self) -> EnvSpec | None:
        """The spec ``gym.make`` gave this env, with this env's own ``max_episode_steps``.

        The time limit is the env's own, not a :class:`gymnasium.wrappers.TimeLimit`: it is a
        time [s] that depends on the options (``time_limit``, else ``v_ref``, ``laps`` and
        the track), which no registered step count could follow. ``gym.make`` sets the spec
        with ``max_episode_steps=None``; it is replaced by :attr:`max_episode_steps`, so a
        ``TimeLimit`` built from this spec (``gym.make(env.spec)``) truncates at the step
        where the env does, with the env's ``info``.
        """
        return self._spec

    @spec.setter
    def spec(self, spec: EnvSpec | None) -> None:
        self._spec = (None if spec is None else
                      dataclasses.replace(spec, max_episode_steps=self.max_episode_steps))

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
            self.time_limit = self._time_limit(self.v_ref)
        if self.traffic is not None:
            self._draw_layout(rng)
        w, c = self.world, self.cars
        k = int(w.n_obstacles[0])
        for rows in (w.obstacles_t0[0, k:], w.obstacles[0, k:], w.gaps[0, k:]):
            rows[:] = np.nan  # a batch's padding, and a sampled scenario's smaller layout
        start_obstacles = w.obstacles_t0[0, :k]
        start_obstacles[:] = self._scenario_obstacles
        s0 = self.scenario.start_s
        y0 = 0.0
        v0 = self.v_ref
        if self.config.randomize:
            s0 = float(rng.uniform(0.0, self.track.length))
            y0 = float(rng.uniform(-0.5, 0.5))
            v0 = float(self.v_ref * rng.uniform(0.8, 1.2))
            # obstacles keep their spacing to the ego start, jittered by +-10 m
            shift = s0 - self.scenario.start_s + rng.uniform(-10.0, 10.0, k)
            start_obstacles[:, IO_S] = (start_obstacles[:, IO_S] + shift) % self.track.length
        sp = self.params.step
        theta_c, _ = heading_curvature(self.params.track, s0)
        x = c.states[0]
        x[:] = 0.0
        x[IX_S] = s0
        x[IX_Y] = y0
        x[IX_PSI] = theta_c
        x[IX_VX] = v0
        x[IX_TAU] = self.nominal_vehicle.drag_torque(v0)  # drag does not depend on friction
        c.inputs[0] = 0.0
        c.times[0] = 0.0
        c.v_refs[0] = self.v_ref
        c.start_s[0] = s0
        c.time_limits[0] = self.time_limit
        c.terms[0] = 0.0
        c.step_costs[0] = 0.0
        c.ends[0] = 0
        c.rewards[0] = 0.0
        obstacles = w.obstacles[0, :k]
        obstacles[:] = start_obstacles
        gaps = w.gaps[0, :k]
        self._plan_overlay = None
        self._trail = []
        ego_clearances(x, obstacles, self.params.xy, self.params.track, sp.ego_a, sp.ego_b,
                       gaps)
        if k and gaps.min() < 0.0:
            j = int(np.argmin(gaps))
            raise ValueError(f"obstacle {j} ({self.obstacles[j].label}) overlaps the ego at "
                             f"its start (s = {s0:.1f} m, gap {gaps[j]:.2f} m): move the "
                             "obstacle or the start")
        self._ended = None
        build_observation(x, self.v_ref, obstacles, self.params.track, self.params.vehicle,
                          sp.half_width, sp.preview_spacing, sp.n_preview,
                          sp.n_obstacles_observed, sp.obstacle_range, c.observations[0])
        info = info_of(w, c, 0, None)
        if self.render_mode == "human":
            self.render()
        return c.observations[0].copy(), info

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
        c = self.cars
        env_step(0, a0, a1, self.world, c, self.params)
        end = int(c.ends[0])
        reason = END_NAMES[end]
        self._ended = reason
        terminated = 0 < end < LAP_COMPLETE
        truncated = end >= LAP_COMPLETE
        if self.render_mode is not None:
            self._trail.append(self.track.to_global(c.states[0, IX_S], c.states[0, IX_Y]))
            if self.render_mode == "human":
                self.render()
        info = info_of(self.world, c, 0, reason)
        return c.observations[0].copy(), float(c.rewards[0]), terminated, truncated, info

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
            state=self.cars.states[0],
            obstacles=self.world.obstacles[0, :self.world.n_obstacles[0]],
            vehicle=self.nominal_vehicle, trail=self._trail, plan=self._plan_overlay,
            time=float(self.cars.times[0]), v_ref=self.v_ref)
        return frame if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
