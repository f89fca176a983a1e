"""Our policies in highway-env (``racetrack-v1``): the state, obstacle and action translation.

:class:`BridgeConfig` says how a highway-env env is configured and driven; the functions here
translate between its world and ours. :class:`ga_drive_env.highway.env.HighwayBridgeEnv` is
the ``gymnasium.Env`` built on them: it gives a policy what ``GaDrive/UrbanLap-v0`` would, our
observation and a :class:`~ga_drive_env.info.StepInfo`, on the
:class:`~ga_drive_env.tracks.track.Track` of highway-env's road
(:func:`ga_drive_env.highway.track.racetrack_track`). World positions and headings need no
conversion (see :mod:`ga_drive_env.highway.track`, *Orientation*).

**highway-env's ego** (``Vehicle`` under ``ContinuousAction``) is a kinematic bicycle with
its CoG at mid-length, ``l_r = LENGTH / 2`` = 2.5 m and wheelbase ``LENGTH`` = 5 m. Each step
holds a steering angle ``delta_h`` and an acceleration ``a``:
``beta = atan(tan(delta_h) / 2)``, velocity ``v (cos(psi + beta), sin(psi + beta))``,
``dpsi/dt = v sin(beta) / l_r``, ``dv/dt = a``. No tyres, no slip limit, no drag, no inertia.

**Mapping** (``BridgeConfig.mapping``). Our policies command rates ``[d(delta)/dt,
d(tau)/dt]`` of a Pacejka single-track car (slip, understeer near mu g, yaw inertia, drag);
highway-env's car follows its steering exactly at any speed. The normalised action is turned
into rates by the env's own scaling (:func:`ga_drive_env.action.input_rates`) and integrated
over the control period into the bridge's records of ``delta`` and ``tau`` (clipped to their
bounds); then one of three mappings drives highway-env:

* ``"emulate"`` (default): our car on their road. The bridge integrates our nominal model
  (mu = 0.7, RK4 at 0.01 s, as our env's plant) over the period from the state it gave the
  policy, and commands the kinematic car to end the period on the predicted course
  ``chi = psi + atan(V_y / V_x)`` and speed ``hypot(V_x, V_y)``: ``beta`` solves
  ``beta + (v dt / l_r) sin(beta) = chi_pred - psi_h`` (highway-env turns its velocity by
  ``beta`` at once and its heading by ``v sin(beta) dt / l_r`` over the step), and
  ``a = (v_pred - v) / dt``. The body states that a kinematic car lacks, ``V_y`` and
  ``omega``, come from that prediction; the rest is measured. The policy thus sees the
  highway-env car's position, course and speed with our car's slip, and its one-step
  predictions are met up to highway-env's Euler step and action limits (+-5 m/s^2,
  +-pi/4 rad). What remains for the scene to test is the road, the traffic and highway-env's
  own collision checks. One difference stays: highway-env's body points along
  ``psi_h = chi - beta_h``, our ellipse along ``chi`` minus our slip; the two differ by the
  kinematic slip (0.14 rad on the racetrack's tightest, 17.5 m turn) less ours.
* ``"curvature"``: their car, our planner. highway-env gets the period-mean steering whose
  kinematic path curvature equals our car's kinematic curvature at ``delta``:
  ``kappa = tan(delta) cos(beta) / L`` with ``tan(beta) = l_r tan(delta) / L`` (ours:
  L = 2.5 m, l_r = 1.4 m), then ``delta_h = atan(2 tan(asin(kappa LENGTH / 2)))``; and the
  period-mean acceleration of our drive-train, ``a = (2 tau / R_r - c_aero V_x^2) / M``.
  This removes the geometric mismatch (a 5 m wheelbase needs about twice our steering for
  the same turn) but not the dynamic one: near mu g our model understeers, highway-env's car
  does not, so every plan predicts the car running wide while it turns in.
* ``"direct"``: ``delta_h = delta`` and the same acceleration, for comparison.

Accelerations never brake through standstill (highway-env would reverse); both channels are
clipped to highway-env's ranges.

**State** (``info["state"]``):

| ours      | ``"emulate"``                              | ``"curvature"``, ``"direct"``      |
|-----------|--------------------------------------------|------------------------------------|
| s, y      | ``Track.to_frenet`` of the ego position; ``s`` unwrapped lap after lap          |
| psi       | course ``psi_h + beta_h`` minus our slip   | highway-env heading ``psi_h``      |
| V_x, V_y  | ``v (cos, sin)`` of our slip angle         | ``v (cos, sin)(beta_h)``           |
| omega     | our model's                                | heading change over the step / dt  |
| delta, tau| the bridge's records (delta 0 and drag-balancing torque at reset)               |

``beta_h = atan(tan(delta_h) / 2)`` is the kinematic car's slip at the steering the bridge
commanded; ``v`` its speed. In every mapping ``psi + atan(V_y / V_x)`` is highway-env's
actual course, so predicted positions start from the true velocity.

**Obstacles**: every other vehicle (and collidable object) becomes a row
``[s, y, theta, V_s, V_y, a, b]``: position by ``to_frenet``, ``theta`` its heading minus
``theta_c(s)``, semi-axes from its ``LENGTH`` x ``WIDTH`` rectangle (:func:`body_ellipse`), and
its measured velocity, which for highway-env's kinematic vehicles is ``v`` along
``heading + beta`` with ``beta`` from their current steering (their ``velocity`` property
ignores ``beta``, which would invent a 1 m/s drift toward the inside of every curve),
projected on the road: ``V_s = v_t / (1 - kappa y)``, ``V_y = v_n``, the curvilinear rates
ds/dt and dy/dt.

**Configuration** (:meth:`BridgeConfig.highway_config`; everything else, including the IDM
traffic and the 300 s ``duration``, is the racetrack's default):

* ``policy_frequency`` 20 Hz, our controllers' rate (racetrack's default is 5 Hz), with
  ``simulation_frequency`` 20 Hz (default 15 Hz; it must be a multiple of the policy rate).
* ``action``: ``ContinuousAction`` with both channels (the default is steering only, with
  the speed held at 10 m/s).
* ``observation``: ``LidarObservation``, the cheapest one measured here (about 1.3 ms per
  step, against 9 ms for ``Kinematics`` and 19 ms for the default occupancy grid). Policies
  never see it: the bridge builds our observation.
* ``terminate_off_road`` off, and the bridge ends the episode as ``"off_road"`` when the
  ego's CoG is beyond the road edge, ``|y| > road_width / 2`` (our env's rule). highway-env's
  own ``on_road`` test checks the one lane it finds closest, and its racetrack has a crack:
  on the slant (``f -> g``) lane 1 sits 5.086 m from lane 0, not 5 m, so an 8.6 cm strip
  along the lane divider belongs to neither lane, and near joints the closest-lane pick can
  flip to the wrong side of the divider. A car straddling the divider there, on the
  asphalt by any measure, is "off road" for highway-env. The bridge env still records that
  flag (:attr:`~ga_drive_env.highway.env.HighwayBridgeEnv.highway_on_road`) so the
  evaluation reports it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ga_drive_env.checks import check_count, check_positive
from ga_drive_env.highway.track import RACETRACK_ID
from ga_drive_env.kernels.chs import wrap_angle
from ga_drive_env.kernels.obstacles import IO_A, IO_B, IO_S, IO_THETA, IO_VS, IO_VY, IO_Y, NO
from ga_drive_env.state import IX_DELTA, IX_OMEGA, IX_PSI, IX_S, IX_TAU, IX_VX, IX_VY, IX_Y, NX
from ga_drive_env.tracks.track import Track
from ga_drive_env.vehicle import VehicleParams, default_vehicle

ENV_PREFIX = "highway:"
"""``--env`` values naming a highway-env id start with this."""
HIGHWAY_LENGTH = 5.0
"""Length of highway-env's ``Vehicle`` [m]; its wheelbase in the kinematic model."""
HIGHWAY_WIDTH = 2.0
"""Width of highway-env's ``Vehicle`` [m]."""
ACCELERATION_RANGE = 5.0
"""``ContinuousAction`` maps +-1 to +-5 m/s^2 [m/s^2]."""
STEERING_RANGE = math.pi / 4.0
"""``ContinuousAction`` maps +-1 to +-pi/4 [rad]."""
MAPPINGS = ("emulate", "curvature", "direct")
"""Values of ``BridgeConfig.mapping`` (module docstring, *Mapping*)."""
ELLIPSE_FITS = ("circumscribed", "inscribed")
"""Values of ``BridgeConfig.ellipse`` (:func:`body_ellipse`)."""
PLANT_STEP = 0.01
"""RK4 step of the ``"emulate"`` mapping's one-period prediction [s] (our env's plant step)."""


@dataclass(frozen=True)
class BridgeConfig:
    """How a highway-env env is configured and driven by our policies."""

    env_id: str = RACETRACK_ID
    """highway-env id whose road is a single lane loop from node ``"a"``."""
    policy_frequency: int = 20
    """Decisions per second [Hz]: our controllers' 20 Hz (racetrack's default is 5 Hz)."""
    simulation_frequency: int = 20
    """highway-env integration rate [Hz]; a multiple of ``policy_frequency``."""
    v_ref: float = 10.0
    """Reference speed [m/s]: racetrack's speed limit, at which its ego starts."""
    duration: float | None = None
    """Episode length [s]; None keeps the env's default (the racetrack's: 300 s)."""
    mapping: str = "emulate"
    """How our inputs drive highway-env's car: one of ``MAPPINGS`` (module docstring)."""
    ellipse: str = "circumscribed"
    """Ellipse standing for each 5 m x 2 m car, ego included (:func:`body_ellipse`)."""

    def __post_init__(self) -> None:
        for name in ("policy_frequency", "simulation_frequency"):
            check_count("BridgeConfig", name, getattr(self, name), 1)
        if self.simulation_frequency % self.policy_frequency:
            raise ValueError(f"BridgeConfig.simulation_frequency ({self.simulation_frequency}) "
                             f"must be a multiple of policy_frequency ({self.policy_frequency})")
        check_positive("BridgeConfig", "v_ref", self.v_ref)
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"BridgeConfig.duration must be None or > 0 s, got {self.duration!r}")
        for name, allowed in (("mapping", MAPPINGS), ("ellipse", ELLIPSE_FITS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"BridgeConfig.{name} must be one of {allowed}, "
                                 f"got {getattr(self, name)!r}")

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.policy_frequency

    @property
    def action_mode(self) -> str:
        """The bridge env's action mode: always ``"rate"`` (as ``UrbanLapEnv``'s default)."""
        return "rate"

    def highway_config(self) -> dict:
        """Top-level keys for highway-env's ``config`` (each replaces the whole key)."""
        config = {"action": {"type": "ContinuousAction", "longitudinal": True, "lateral": True},
                  "observation": {"type": "LidarObservation"},
                  "policy_frequency": self.policy_frequency,
                  "simulation_frequency": self.simulation_frequency,
                  "terminate_off_road": False}
        if self.duration is not None:
            config["duration"] = self.duration
        return config


def body_ellipse(length: float, width: float, fit: str = "circumscribed") -> tuple[float, float]:
    """Semi-axes (a, b) [m] of the ellipse standing for a ``length`` x ``width`` rectangle [m].

    ``"circumscribed"``: ``(length, width) / sqrt(2)``, the smallest-area ellipse containing
    the rectangle, so a positive ellipse gap guarantees that highway-env's rectangles do not
    touch. ``"inscribed"``: ``(length, width) / 2``, which touches the sides but leaves the
    corners out, up to 0.8 m beyond the ellipse on a 5 m x 2 m car.
    """
    if fit not in ELLIPSE_FITS:
        raise ValueError(f"fit must be one of {ELLIPSE_FITS}, got {fit!r}")
    scale = 1.0 / math.sqrt(2.0) if fit == "circumscribed" else 0.5
    return scale * length, scale * width


def highway_vehicle(fit: str = "circumscribed") -> VehicleParams:
    """Our nominal car (dynamics, mu = 0.7) with highway-env's 5 m x 2 m body and its ellipse."""
    return dataclasses.replace(default_vehicle(), length=HIGHWAY_LENGTH, width=HIGHWAY_WIDTH,
                               semi_axes=body_ellipse(HIGHWAY_LENGTH, HIGHWAY_WIDTH, fit))


def make_highway_env(config: BridgeConfig, render_mode: str | None = None):
    """``gym.make`` of ``config.env_id`` with :meth:`BridgeConfig.highway_config`."""
    import gymnasium as gym
    import highway_env  # noqa: F401  (registers the highway-env ids)

    return gym.make(config.env_id, config=config.highway_config(), render_mode=render_mode)


def kinematic_slip(steering: float) -> float:
    """highway-env's CoG slip angle ``beta = atan(tan(delta_h) / 2)`` [rad]."""
    return math.atan(0.5 * math.tan(steering))


def curvature_steering(delta: float, vehicle: VehicleParams) -> float:
    """The highway-env steering [rad] with our kinematic path curvature at ``delta`` [rad].

    ``kappa = tan(delta) cos(beta) / L``, ``tan(beta) = l_r tan(delta) / L`` for our car;
    ``sin(beta_h) = kappa LENGTH / 2`` and ``tan(delta_h) = 2 tan(beta_h)`` for highway-env's.
    """
    tan_delta = math.tan(delta)
    beta = math.atan(vehicle.l_r * tan_delta / vehicle.wheelbase)
    kappa = tan_delta * math.cos(beta) / vehicle.wheelbase
    beta_h = math.asin(min(max(0.5 * HIGHWAY_LENGTH * kappa, -1.0), 1.0))
    return math.atan(2.0 * math.tan(beta_h))


def course_steering(turn: float, speed: float, dt: float) -> float:
    """The highway-env steering [rad] that turns the course by ``turn`` [rad] in one step.

    Solves ``beta + c sin(beta) = turn``, ``c = speed dt / l_r`` (increasing in ``beta``),
    by bisection within highway-env's +-pi/4 steering, then ``delta_h = atan(2 tan(beta))``.
    """
    beta_max = kinematic_slip(STEERING_RANGE)
    c = max(speed, 0.0) * dt / (0.5 * HIGHWAY_LENGTH)
    lo, hi = -beta_max, beta_max
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if mid + c * math.sin(mid) < turn:
            lo = mid
        else:
            hi = mid
    return math.atan(2.0 * math.tan(0.5 * (lo + hi)))


def drive_acceleration(tau: float, vx: float, vehicle: VehicleParams) -> float:
    """Longitudinal acceleration [m/s^2] of our car at torque ``tau`` [N m] and ``vx`` [m/s]."""
    return (2.0 * tau / vehicle.r_r - vehicle.drag_force(vx)) / vehicle.m


def obstacle_rows(track: Track, xy: np.ndarray, headings: np.ndarray, velocities: np.ndarray,
                  semi_axes: np.ndarray) -> np.ndarray:
    """Obstacle rows ``(K, NO)`` ``[s, y, theta, V_s, V_y, a, b]`` from world-frame vehicles.

    Args:
        track: the road.
        xy: (K, 2) centres [m].
        headings: (K,) body headings [rad].
        velocities: (K, 2) world velocities [m/s].
        semi_axes: (K, 2) ellipse semi-axes (a, b) [m] (:func:`body_ellipse`).
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    out = np.empty((len(xy), NO))
    if not len(xy):
        return out
    s, y = track.to_frenet(xy[:, 0], xy[:, 1])
    theta_c = track.heading(s)
    kappa = track.curvature(s)
    t = np.column_stack((np.cos(theta_c), np.sin(theta_c)))
    n = np.column_stack((-t[:, 1], t[:, 0]))
    v = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
    out[:, IO_S] = s
    out[:, IO_Y] = y
    out[:, IO_THETA] = wrap_angle(np.asarray(headings, dtype=np.float64) - theta_c)
    out[:, IO_VS] = (v * t).sum(axis=1) / (1.0 - kappa * y)
    out[:, IO_VY] = (v * n).sum(axis=1)
    out[:, IO_A:IO_B + 1] = np.asarray(semi_axes, dtype=np.float64).reshape(-1, 2)
    return out


def ego_state(track: Track, xy: np.ndarray, course: float, slip: float, speed: float,
              omega: float, delta: float, tau: float, s_previous: float | None) -> np.ndarray:
    """Our state (NX,) of a car at ``xy`` moving at ``speed`` along ``course``.

    Args:
        track: the road.
        xy: (2,) CoG [m].
        course: direction of the CoG's velocity [rad].
        slip: body slip angle, course minus heading [rad]: ``psi = course - slip``,
            ``(V_x, V_y) = speed (cos, sin)(slip)``.
        speed: CoG speed [m/s].
        omega: yaw rate [rad/s].
        delta: our steering angle [rad].
        tau: our wheel torque [N m].
        s_previous: the unwrapped ``s`` of the previous step [m], or None at reset.
    """
    s, y = track.to_frenet(float(xy[0]), float(xy[1]))
    s = float(s)
    if s_previous is not None:
        ds = (s - s_previous + 0.5 * track.length) % track.length - 0.5 * track.length
        s = s_previous + ds
    x = np.empty(NX)
    x[IX_S], x[IX_Y], x[IX_PSI] = s, float(y), course - slip
    x[IX_VX], x[IX_VY] = speed * math.cos(slip), speed * math.sin(slip)
    x[IX_OMEGA], x[IX_DELTA], x[IX_TAU] = omega, delta, tau
    return x

