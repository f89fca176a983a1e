"""Hypothesis: single-track model and env invariants over any in-bounds state, input or action.

docs/design.md §13: the plant never returns NaN, whatever the state. Each test's docstring
names the bug it is there to catch; each was checked to fail against that bug (a mutated copy of the
package) before it was kept.

The state box is the physically meaningful one: on the road (|y| <= 2.75 m, half the road
width), any heading, 0 <= V_x <= 25 m/s, |V_y| <= 3 m/s, |omega| <= 2 rad/s, and the
actuators anywhere inside their bounds (|delta| <= 0.5 rad, tau in [-1200, 600] N m). Inputs
are any rates inside the bounds (|d delta/dt| <= 1 rad/s, |d tau/dt| <= 5000 N m/s).
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import event, example, given, settings
from hypothesis import strategies as st

import ga_drive_env
from ga_drive_env.env import CONTROL_PERIOD, PLANT_STEP
from ga_drive_env.info import TERMINATION_REASONS, TRUNCATION_REASONS
from ga_drive_env.kernels.chs import TrackTable
from ga_drive_env.kernels.vehicle import integrate
from ga_drive_env.observation import OBS_LIMIT
from ga_drive_env.scenarios import SCENARIO_NAMES, get_scenario
from ga_drive_env.state import (
    IU_DDELTA,
    IU_DTAU,
    IX_DELTA,
    IX_OMEGA,
    IX_PSI,
    IX_TAU,
    IX_VX,
    IX_VY,
    IX_Y,
    NX,
)
from ga_drive_env.vehicle import VehicleKernelParams, default_vehicle
from planners.ga_mpc import GAConfig

MODEL = settings(max_examples=60, deadline=None)
ENV = settings(max_examples=40, deadline=None)

NOMINAL = default_vehicle()
PLANT_MUS = tuple(sorted({mu for name in SCENARIO_NAMES for mu in get_scenario(name).mus}))
"""Every plant friction a scenario uses [-] (the friction sweep goes down to 0.2)."""
PLANT_STEPPING = (PLANT_STEP, round(CONTROL_PERIOD / PLANT_STEP))
"""The env's plant: 5 RK4 steps of 0.01 s per control period."""
PLANNER_STEPPING = (GAConfig().model_dt, GAConfig().n_sub)
"""GA-MPC's prediction model: RK4 steps of 0.06 s, two per 0.12 s horizon step."""
RK4_ENERGY_SLACK = (1e-3, 1.0)
"""Relative [-] and absolute [J] allowance for RK4's error in the energy bound."""

# --- strategies ----------------------------------------------------------------------------
states = st.tuples(
    st.floats(-500.0, 1500.0),  # s [m]: any lap, negative too; only look-ups wrap it
    st.floats(-2.75, 2.75),  # y [m]
    st.floats(-20.0, 20.0),  # psi [rad]: any heading, several turns
    st.floats(0.0, 25.0),  # V_x [m/s], from rest
    st.floats(-3.0, 3.0),  # V_y [m/s]
    st.floats(-2.0, 2.0),  # omega [rad/s]
    st.floats(-NOMINAL.delta_max, NOMINAL.delta_max),  # delta [rad]
    st.floats(NOMINAL.tau_min, NOMINAL.tau_max),  # tau [N m]
).map(np.array)
inputs = st.tuples(
    st.floats(-NOMINAL.ddelta_max, NOMINAL.ddelta_max),
    st.floats(-NOMINAL.dtau_max, NOMINAL.dtau_max),
).map(np.array)
unit_actions = st.just((0.0, 0.0)) | st.tuples(st.floats(-1.0, 1.0, width=32),
                                               st.floats(-1.0, 1.0, width=32))
action_runs = st.lists(st.tuples(unit_actions, st.integers(1, 40)), min_size=1, max_size=10)
"""Piecewise-constant action sequences: (action, repeats) runs, up to 400 control steps.
Held actions reach the road edge, a short lap and the time limit, and (zero: hold the
wheel) the traffic scenario's first car; iid noise would mostly average out."""


def plant(mu: float) -> VehicleKernelParams:
    """Kernel parameters of the nominal car on a road of friction ``mu``."""
    return dataclasses.replace(NOMINAL, mu=mu).kernel()


def step(x: np.ndarray, u: np.ndarray, stepping: tuple[float, int], table: TrackTable,
         p: VehicleKernelParams) -> np.ndarray:
    """One held-input interval of ``integrate``: ``stepping = (dt [s], n_sub)``."""
    out = np.empty(NX)
    integrate(x, u, stepping[0], stepping[1], table, p, out, np.empty((5, NX)))
    return out


def kinetic_energy(x: np.ndarray, p: VehicleKernelParams) -> float:
    """Translational plus yaw kinetic energy, M (V_x^2 + V_y^2) / 2 + J omega^2 / 2 [J]."""
    return 0.5 * p.m * (x[IX_VX] ** 2 + x[IX_VY] ** 2) + 0.5 * p.j * x[IX_OMEGA] ** 2


def energy_gain_bound(x: np.ndarray, u: np.ndarray, p: VehicleKernelParams,
                      horizon: float) -> float:
    """Upper bound on the kinetic energy eq:GA_model can gain in ``horizon`` [s] [J].

    With E = M (V_x^2 + V_y^2) / 2 + J omega^2 / 2, eq:GA_model gives (the omega V_y and
    -omega V_x terms cancel) the power

        P = 2 F_rl V_x - F_aero V_x + 2 F_rc (V_y - l_r omega)
            + 2 F_fc (cos(delta) (V_y + l_f omega) - V_x sin(delta)).

    Drag is dissipative and a faded brake never pushes, so the drive term is at most
    ``2 max(tau, 0) / R_r v``. A Pacejka force has the sign of ``-alpha`` (C < 2), so with
    k = V_x + eps > 0 the rear term is ``-2 D g(alpha_r) k alpha_r <= 0``. The front term is
    the same up to the gap between the small-angle slip of eq:GA_model4 and the true one,
    ``eps delta - V_x (tan(delta) - delta)``. Hence

        P <= 2 tau_hi^+ / R_r v_hi + 2 D (eps_hi delta_hi + v_hi (tan(delta_hi) - delta_hi))

    with the torque and steering reachable at the input rates ``u`` (RK4's stages may pass
    a bound before the end-of-step clip), and the speed and eps bounded by the largest
    acceleration ``(2 tau_hi^+ / R_r + 4 D) / M`` (the omega terms only turn the velocity).
    """
    d = p.mu * p.fz
    tau_hi = max(x[IX_TAU] + max(u[IU_DTAU], 0.0) * horizon, 0.0)
    delta_hi = abs(x[IX_DELTA]) + abs(u[IU_DDELTA]) * horizon
    a_max = (2.0 * tau_hi / p.r_r + 4.0 * d) / p.m
    v_hi = math.hypot(x[IX_VX], x[IX_VY]) + a_max * horizon
    eps_hi = p.eps0 * math.exp(a_max * horizon)  # V_x >= -a_max t from V_x >= 0
    power = (2.0 * tau_hi / p.r_r * v_hi
             + 2.0 * d * (eps_hi * delta_hi + v_hi * (math.tan(delta_hi) - delta_hi)))
    return horizon * power


def mirrored(x: np.ndarray) -> np.ndarray:
    """Reflection about the centreline of a straight: y, psi, V_y, omega, delta change sign."""
    m = x.copy()
    for i in (IX_Y, IX_PSI, IX_VY, IX_OMEGA, IX_DELTA):
        m[i] = -x[i]
    return m


# --- (a) the single-track model ------------------------------------------------------------
@pytest.mark.parametrize(("stepping", "mus"), [(PLANT_STEPPING, PLANT_MUS),
                                               (PLANNER_STEPPING, (NOMINAL.mu,))],
                         ids=["plant-0.01sx5", "planner-0.06sx2"])
@MODEL
@given(x=states, u=inputs, mu_index=st.integers(0, len(PLANT_MUS) - 1))
@example(x=np.array([0.0, 0.0, 0.0, 0.0, 3.0, 2.0, 0.5, -1200.0]), u=np.array([1.0, -5000.0]),
         mu_index=0)
def test_model_step_is_finite_with_actuators_in_bounds(urban_lap, stepping, mus, x, u,
                                                       mu_index):
    """Any in-box state and input gives a finite next state with delta and tau in bounds.

    Catches: slip angles divided by V_x alone (NaN/ZeroDivision at rest; the explicit
    example starts at V_x = 0 skidding sideways with full lock); a missing end-of-step clip
    of delta or tau (0.499 rad + 1 rad/s x 0.01 s leaves the bound).
    """
    p = plant(mus[mu_index % len(mus)])
    out = step(x, u, stepping, urban_lap.table(), p)
    assert np.isfinite(out).all(), out
    assert -p.delta_max <= out[IX_DELTA] <= p.delta_max
    assert p.tau_min <= out[IX_TAU] <= p.tau_max


@pytest.mark.parametrize(("stepping", "mus"), [(PLANT_STEPPING, PLANT_MUS),
                                               (PLANNER_STEPPING, (NOMINAL.mu,))],
                         ids=["plant-0.01sx5", "planner-0.06sx2"])
@MODEL
@given(x=states, u=inputs, mu_index=st.integers(0, len(PLANT_MUS) - 1))
@example(x=np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1200.0]), u=np.array([0.0, 0.0]),
         mu_index=0)  # full brake at rest: the car must not drive itself backwards
def test_model_gains_no_more_energy_than_the_drive_can_supply(urban_lap, stepping, mus, x, u,
                                                             mu_index):
    """Kinetic energy grows at most by the bound of :func:`energy_gain_bound` (+ RK4 slack).

    Catches: a tyre force with the wrong sign (it then pushes along the slip and feeds
    energy in: finite, bounded actuators, but up to kJ above the bound per step); a wrong
    sign or factor in the omega V_y / -omega V_x coupling or the yaw moment (no longer
    power-neutral); a missing brake fade (braking at rest drives the car backwards, which
    shows as energy gained from a brake). Not caught here: dropping the low-speed RK4
    sub-steps at 0.06 s (saturating tyres keep that chatter bounded; tests/unit covers it).
    """
    p = plant(mus[mu_index % len(mus)])
    horizon = stepping[0] * stepping[1]
    out = step(x, u, stepping, urban_lap.table(), p)
    e0 = kinetic_energy(x, p)
    gain = kinetic_energy(out, p) - e0
    rel, absolute = RK4_ENERGY_SLACK
    assert gain <= energy_gain_bound(x, u, p, horizon) + rel * e0 + absolute


# --- (c) mirror symmetry on a straight -----------------------------------------------------
@MODEL
@given(x=states, us=st.lists(inputs, min_size=1, max_size=10))
@example(x=np.array([0.0, 0.0, 0.0, 8.0, 0.0, 0.0, 0.0, 100.0]),
         us=[np.array([1.0, 0.0])] * 10)
@example(x=np.array([0.0, 0.5, 0.1, 8.0, 0.5, 0.3, -0.5, 100.0]),
         us=[np.array([-1.0, 0.0])] * 3)  # steering held against its bound
def test_mirrored_state_and_steering_give_mirrored_trajectory(make_straight_table, x, us):
    """Reflecting start and steering about a straight's centreline reflects the trajectory.

    From ``x`` with rates ``(+ddelta, dtau)`` and from ``mirrored(x)`` with ``(-ddelta,
    dtau)``, up to 10 control periods of the plant: y, psi, V_y, omega, delta come out
    opposite, s, V_x, tau equal. The first explicit example is the plain case: from the
    centreline, steering +u and -u.

    Catches: a lateral term that is not odd (an ``abs`` in a slip angle), asymmetric
    steering saturation (clip to [-0.9, 1] delta_max) or rate cut-off (``<`` on one side,
    ``>=`` on the other; the second example holds the wheel at its bound), a constant
    offset added to y'.
    """
    table = make_straight_table(1000.0, 1001)
    p = NOMINAL.kernel()
    a, b = x, mirrored(x)
    for u in us:
        a = step(a, u, PLANT_STEPPING, table, p)
        b = step(b, np.array([-u[0], u[1]]), PLANT_STEPPING, table, p)
    np.testing.assert_allclose(b, mirrored(a), rtol=1e-12, atol=1e-9)


@MODEL
@given(vx=st.floats(2.0, 25.0), ddelta=st.floats(0.1, NOMINAL.ddelta_max),
       tau=st.floats(0.0, NOMINAL.tau_max), n=st.integers(5, 10))
def test_steering_left_from_the_centreline_moves_left(make_straight_table, vx, ddelta, tau, n):
    """Positive steering rate turns the car left: y > 0, psi > 0 (y left positive, design.md §1).

    Catches: a global sign flip of steering or of the lateral force, which the mirror test
    cannot see (a flipped model is still mirror-symmetric).
    """
    x = np.array([0.0, 0.0, 0.0, vx, 0.0, 0.0, 0.0, tau])
    table = make_straight_table(1000.0, 1001)
    for _ in range(n):
        x = step(x, np.array([ddelta, 0.0]), PLANT_STEPPING, table, NOMINAL.kernel())
    assert x[IX_Y] > 0.0 and x[IX_PSI] > 0.0


# --- (b) the env -----------------------------------------------------------------------------
@pytest.mark.parametrize("scenario", SCENARIO_NAMES)
@ENV
@given(runs=action_runs, seed=st.integers(0, 2**16), mode=st.sampled_from(("rate", "absolute")),
       randomize=st.booleans(), time_limit=st.sampled_from((None, 1.0, 4.0)),
       laps=st.sampled_from((1.0, 0.05)), choice=st.integers(0, 2**16))
@example(runs=[((0.0, 0.0), 40)] * 2, seed=0, mode="rate", randomize=False, time_limit=None,
         laps=0.05, choice=0)  # wheel held: lap_complete after 22.5 m on every scenario
@example(runs=[((0.0, 0.0), 40)] * 10, seed=0, mode="rate", randomize=False, time_limit=None,
         laps=1.0, choice=0)  # collision (parked, traffic), off_road at turn 1 (lap, friction)
def test_env_stays_finite_and_in_its_spaces(scenario, runs, seed, mode, randomize, time_limit,
                                            laps, choice):
    """Random in-box actions keep obs in ``observation_space``, everything finite, and
    each ending named.

    Per step: obs is float32, inside the Box (so finite) and nowhere saturated at the
    +-OBS_LIMIT clip; reward and ``info["state"]`` are finite. Every ending has
    ``info["termination"]`` in TERMINATION_REASONS when ``terminated``, in
    TRUNCATION_REASONS when ``truncated``, and None while running. Explicit examples drive
    into lap_complete, collision and off_road; loss_of_control is left to tests/env.

    Catches: an unnormalised observation feature (a raw tau of 600 N m saturates the clip;
    without the clip it leaves the Box); NaN reaching the observation (the clip passes NaN
    through); a float64 observation; an ending under the wrong flag (lap_complete as
    terminated) or with a misspelt or missing reason.
    """
    spec = get_scenario(scenario)
    mu = spec.mus[choice % len(spec.mus)]
    v_ref = spec.v_refs[choice % len(spec.v_refs)]
    env = gym.make(ga_drive_env.ENV_ID, scenario=scenario, mu=mu, v_ref=v_ref,
                   action_mode=mode, randomize=randomize, time_limit=time_limit, laps=laps)
    obs, info = env.reset(seed=seed)
    assert env.observation_space.contains(obs) and np.abs(obs).max() < OBS_LIMIT, obs
    assert info["termination"] is None
    try:
        for action, repeats in runs:
            for _ in range(repeats):
                obs, reward, terminated, truncated, info = env.step(
                    np.array(action, dtype=np.float32))
                assert obs.dtype == np.float32 and env.observation_space.contains(obs), obs
                assert np.abs(obs).max() < OBS_LIMIT, obs  # a saturated feature lost its value
                assert math.isfinite(reward) and np.isfinite(info["state"]).all()
                reason = info["termination"]
                if terminated:
                    assert reason in TERMINATION_REASONS
                elif truncated:
                    assert reason in TRUNCATION_REASONS
                else:
                    assert reason is None
                if terminated or truncated:
                    event(f"ended: {reason}")
                    return
        event("still running")
    finally:
        env.close()
