"""HighwayBridgeEnv: a highway-env scene as a ``gymnasium.Env`` with our observation and info."""

from __future__ import annotations

import math
import time

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ga_drive_env.action import MODE_RATE, input_rates
from ga_drive_env.config import EnvConfig
from ga_drive_env.cost import CostWeights
from ga_drive_env.highway.bridge import (
    ACCELERATION_RANGE,
    PLANT_STEP,
    STEERING_RANGE,
    BridgeConfig,
    body_ellipse,
    course_steering,
    curvature_steering,
    drive_acceleration,
    ego_state,
    highway_vehicle,
    kinematic_slip,
    make_highway_env,
    obstacle_rows,
)
from ga_drive_env.highway.track import racetrack_track
from ga_drive_env.info import StepInfo
from ga_drive_env.kernels.cost import stage_cost
from ga_drive_env.kernels.ellipse import ellipse_gap
from ga_drive_env.kernels.step import COLLISION, STATUS_NAMES, status_of
from ga_drive_env.kernels.vehicle import integrate
from ga_drive_env.observation import build_observation, observation_space
from ga_drive_env.state import IX_DELTA, IX_OMEGA, IX_PSI, IX_S, IX_TAU, IX_VX, IX_VY, NX
from ga_drive_env.tracks.track import Track
from ga_drive_env.vehicle import VehicleParams

NO_GAPS = np.empty(0)
"""Gaps handed to :func:`~ga_drive_env.kernels.step.status_of`: collisions are highway-env's."""


class HighwayBridgeEnv(gym.Env):
    """A highway-env scene (``racetrack-v1``) driven like ``GaDrive/UrbanLap-v0``.

    The env builds highway-env's env from a :class:`~ga_drive_env.highway.bridge.BridgeConfig`
    and translates both ways (module docstring of :mod:`ga_drive_env.highway.bridge`): our
    normalised rate action becomes highway-env's ``[acceleration, steering]``, and its scene
    becomes our observation and :class:`~ga_drive_env.info.StepInfo`, on the
    :class:`~ga_drive_env.tracks.track.Track` of its road. So every policy, and
    :func:`planners.evaluation.episode.run_episode`, runs on it unchanged.

    ## Action space
    ``Box(-1, 1, (2,), float32)``, held for one control period (``1 / policy_frequency``,
    0.05 s), with ``UrbanLapEnv``'s ``action_mode="rate"`` meaning: d(delta)/dt (+-1 =
    +-1.0 rad/s) and d(tau)/dt (+-1 = +-5000 N m/s) of our car. A non-finite action raises.

    ## Observation space
    ``UrbanLapEnv``'s with the default :class:`~ga_drive_env.config.EnvConfig`
    (:mod:`ga_drive_env.observation`), built from the translated state and obstacles.

    ## Reward
    highway-env's own reward of the step (also ``info["reward_terms"]["highway_reward"]``).
    ``info["stage_cost"]`` is the paper's stage cost, as in ``UrbanLapEnv``.

    ## Starting state
    highway-env's reset with the same seed; our ``delta`` is 0 and ``tau`` balances drag.

    ## Episode end
    ``info["termination"]`` takes ``UrbanLapEnv``'s reasons. Terminated on ``collision``
    (highway-env's ``crashed``, its rectangles), ``off_road`` (CoG beyond the road edge,
    ``|y| > road_width / 2``) or ``loss_of_control`` (heading error > 90 deg or sideslip
    > 45 deg), the last two judged by :func:`ga_drive_env.kernels.step.status_of`.
    Truncated on ``time_limit``: highway-env's ``duration`` (the racetrack's: 300 s). There is
    no ``lap_complete``.

    ## Arguments
    ``config`` (:class:`~ga_drive_env.highway.bridge.BridgeConfig`), ``render_mode``
    (passed to highway-env), ``track`` (default: the road of ``config.env_id``) and
    ``vehicle`` (our nominal car; default
    :func:`~ga_drive_env.highway.bridge.highway_vehicle`).

    ## Attributes
    ``track``, ``nominal_vehicle``, ``dt`` and ``config.action_mode`` are those
    ``UrbanLapEnv`` has (:meth:`planners.context.PolicyContext.from_env` reads them).
    ``highway_env`` is the wrapped highway-env env; ``highway_action``, ``highway_on_road``,
    ``highway_off_road_steps`` and ``step_seconds`` record what the evaluation reports.

    ## Version history
    * v0: initial release (a ``gymnasium.Env`` since issue 11).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(self, config: BridgeConfig | None = None, render_mode: str | None = None, *,
                 track: Track | None = None, vehicle: VehicleParams | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or "
                             f"None, got {render_mode!r}")
        self.config = config or BridgeConfig()
        self.render_mode = render_mode
        self.track = track if track is not None else racetrack_track(self.config.env_id)
        self.nominal_vehicle = vehicle or highway_vehicle(self.config.ellipse)
        self.dt = self.config.dt
        self.highway_env = make_highway_env(self.config, render_mode)
        self._obs_config = EnvConfig()
        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.observation_space = observation_space(self._obs_config.n_preview,
                                                   self._obs_config.n_obstacles_observed)
        self._table = self.track.table()
        self._cost = CostWeights().kernel(self.nominal_vehicle,
                                          (self.track.bound_low, self.track.bound_high))
        self._u = np.zeros(2)
        self._work = np.empty((5, NX))
        self.highway_action = np.zeros(2, dtype=np.float32)
        """The last action sent to highway-env, normalised ``[acceleration, steering]``."""
        self.highway_on_road = True
        """highway-env's own ``on_road`` flag of the ego after the last step."""
        self.highway_off_road_steps = 0
        """Steps of this episode after which ``highway_on_road`` was False."""
        self.step_seconds = 0.0
        """Wall time spent in :meth:`step` this episode (highway-env and translation) [s]."""
        self.obstacle_names: tuple[str, ...] = ()
        """Names of the obstacle rows, in order (set at reset)."""

    @property
    def v_ref(self) -> float:
        """Reference speed [m/s] (``config.v_ref``)."""
        return self.config.v_ref

    # ------------------------------------------------------------------ episode
    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[np.ndarray, StepInfo]:
        """Reset highway-env with ``seed``; ``options`` are not used."""
        super().reset(seed=seed)
        self.highway_env.reset(seed=seed)
        ego = self._ego()
        self._delta = 0.0
        self._tau = self.nominal_vehicle.drag_torque(float(ego.speed))
        self._steering = 0.0
        self._omega = 0.0
        self._slip = 0.0
        self._s = None
        self._start_s = None
        self._u = np.zeros(2)
        self._reward = 0.0
        self.highway_action = np.zeros(2, dtype=np.float32)
        self.highway_on_road = bool(ego.on_road)
        self.highway_off_road_steps = 0
        self.step_seconds = 0.0
        self._others = self._other_vehicles()
        self._axes = np.array([body_ellipse(o.LENGTH, o.WIDTH, self.config.ellipse)
                               for o in self._others]).reshape(-1, 2)
        self.obstacle_names = tuple(f"{type(o).__name__} {i}" for i, o in enumerate(self._others))
        return self.observe()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, StepInfo]:
        """Apply one normalised rate action for one control period (class docstring)."""
        start = time.perf_counter()
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,) or not np.isfinite(a).all():
            raise ValueError(f"action must be finite with shape (2,), got {a!r}")
        ego = self._ego()
        speed, heading = float(ego.speed), float(ego.heading)
        delta, tau = self._highway_inputs(a, speed, heading)
        _, reward, _, time_up, _ = self.highway_env.step(self.highway_action)
        ego = self._ego()
        self.highway_on_road = bool(ego.on_road)
        self.highway_off_road_steps += not self.highway_on_road
        steering = float(ego.action["steering"])  # as applied (their mapping runs in float32)
        self._delta, self._tau, self._steering = float(delta), float(tau), steering
        if self.config.mapping != "emulate":
            self._slip = kinematic_slip(steering)
            self._omega = (float(ego.heading) - heading) / self.dt
        self._reward = float(reward)
        obs, info = self.observe()
        status = (COLLISION if ego.crashed else
                  status_of(info["state"], NO_GAPS, self._table, 0.5 * self.track.road_width))
        reason = STATUS_NAMES[status]
        terminated = reason is not None
        truncated = not terminated and bool(time_up)
        if truncated:
            reason = "time_limit"
        info["termination"] = reason
        self.step_seconds += time.perf_counter() - start
        return obs, self._reward, terminated, truncated, info

    def _highway_inputs(self, a: np.ndarray, speed: float, heading: float
                        ) -> tuple[float, float]:
        """Set ``highway_action`` for action ``a`` (bridge's *Mapping*); (delta, tau) at the end.

        Args:
            a: (2,) normalised rate action.
            speed: highway-env ego's speed now [m/s].
            heading: its heading now [rad].
        """
        v = self.nominal_vehicle
        input_rates(float(a[0]), float(a[1]), MODE_RATE, self._delta, self._tau, self.dt,
                    v.kernel(), self._u)
        if self.config.mapping == "emulate":
            x = self._state
            predicted = np.empty(NX)
            integrate(x, self._u, PLANT_STEP, round(self.dt / PLANT_STEP), self._table,
                      v.kernel(), predicted, self._work)
            if not np.isfinite(predicted).all():  # never feed highway-env NaN: hold course
                predicted[:] = x
            slip = math.atan2(predicted[IX_VY], predicted[IX_VX])
            turn = predicted[IX_PSI] + slip - heading
            steering = course_steering(turn, speed, self.dt)
            accel = (math.hypot(predicted[IX_VX], predicted[IX_VY]) - speed) / self.dt
            delta, tau = predicted[IX_DELTA], predicted[IX_TAU]
            self._slip, self._omega = slip, predicted[IX_OMEGA]
        else:
            delta = min(max(self._delta + self._u[0] * self.dt, -v.delta_max), v.delta_max)
            tau = min(max(self._tau + self._u[1] * self.dt, v.tau_min), v.tau_max)
            mean_delta = 0.5 * (self._delta + delta)
            steering = (curvature_steering(mean_delta, v) if self.config.mapping == "curvature"
                        else mean_delta)
            accel = drive_acceleration(0.5 * (self._tau + tau), speed, v)
        steering = min(max(steering, -STEERING_RANGE), STEERING_RANGE)
        accel = min(max(accel, -speed / self.dt, -ACCELERATION_RANGE), ACCELERATION_RANGE)
        self.highway_action = np.array([accel / ACCELERATION_RANGE, steering / STEERING_RANGE],
                                       dtype=np.float32)  # the dtype of highway-env's Box
        return delta, tau

    def render(self):
        """highway-env's rendering (``render_mode`` was passed to it)."""
        return self.highway_env.render()

    def close(self) -> None:
        """Close highway-env."""
        self.highway_env.close()

    # ------------------------------------------------------------------ translation
    def _ego(self):
        return self.highway_env.unwrapped.vehicle

    def _other_vehicles(self) -> list:
        road = self.highway_env.unwrapped.road
        ego = self._ego()
        return ([o for o in road.vehicles if o is not ego]
                + [o for o in road.objects if getattr(o, "collidable", True)])

    def obstacles(self) -> np.ndarray:
        """(K, NO) rows of the other vehicles now (module docstring of the bridge)."""
        others = self._others
        xy = np.array([o.position for o in others], dtype=np.float64).reshape(-1, 2)
        headings = np.array([o.heading for o in others], dtype=np.float64)
        course = headings + np.array([kinematic_slip(getattr(o, "action", {}).get("steering", 0.0))
                                      for o in others])
        speeds = np.array([o.speed for o in others], dtype=np.float64)
        velocities = speeds[:, None] * np.column_stack((np.cos(course), np.sin(course)))
        return obstacle_rows(self.track, xy, headings, velocities, self._axes)

    def clearances(self) -> np.ndarray:
        """(K,) accurate world-frame gaps [m] between the ego's and the others' ellipses."""
        ego = self._ego()
        a, b = self.nominal_vehicle.semi_axes
        return np.array([ellipse_gap(float(ego.position[0]), float(ego.position[1]),
                                     float(ego.heading), a, b, float(o.position[0]),
                                     float(o.position[1]), float(o.heading), oa, ob)
                         for o, (oa, ob) in zip(self._others, self._axes, strict=True)])

    def observe(self) -> tuple[np.ndarray, StepInfo]:
        """Our observation and ``info`` of the scene as it is now (termination None)."""
        ego = self._ego()
        course = float(ego.heading) + kinematic_slip(self._steering)
        x = ego_state(self.track, ego.position, course, self._slip, float(ego.speed),
                      self._omega, self._delta, self._tau, self._s)
        self._state = x.copy()
        self._s = float(x[IX_S])
        if self._start_s is None:
            self._start_s = self._s
        obstacles = self.obstacles()
        gaps = self.clearances()
        cfg = self._obs_config
        obs = np.zeros(self.observation_space.shape, dtype=np.float32)
        build_observation(x, self.v_ref, obstacles, self._table, self.nominal_vehicle.kernel(),
                          0.5 * self.track.road_width, cfg.preview_spacing, cfg.n_preview,
                          cfg.n_obstacles_observed, cfg.obstacle_range, obs)
        info = StepInfo(
            state=x, obstacles=obstacles, v_ref=self.v_ref,
            time=float(self.highway_env.unwrapped.time), progress=self._s - self._start_s,
            min_clearance=float(gaps.min()) if gaps.size else math.inf, clearances=gaps,
            input=self._u.copy(),
            stage_cost=stage_cost(x, self._u, self.v_ref, gaps, self._cost, self.dt),
            termination=None, reward_terms={"highway_reward": self._reward})
        return obs, info
