"""The online friction estimator (planners.estimation) on simulated plant trajectories."""

import dataclasses
import math

import numpy as np
import pytest
from conftest import straight_table

from ga_drive_env.kernels.vehicle import integrate
from ga_drive_env.state import IX_DELTA, IX_OMEGA, IX_TAU, IX_VX, IX_VY, NX
from ga_drive_env.vehicle import default_vehicle
from planners.estimation import (
    FrictionEstimator,
    FrictionEstimatorConfig,
    friction_regressors,
    settling_time,
    unit_friction,
)

DT = 0.05
"""Control period [s]."""
SPEED = 8.0
"""Test speed [m/s]."""
TABLE = straight_table(2000.0, 4001)


def weave(mu, duration=20.0, period=2.5, start=2.0, mu_after=None, switch=math.inf):
    """Plant states every control period: 8 m/s on a straight, then a sinusoidal weave.

    The steering amplitude asks for a peak lateral acceleration of about 0.6 mu g (kinematic
    estimate v^2 delta / L), so the tyres are loaded but not saturated at every mu. The
    plant's friction is ``mu`` until ``switch`` [s], then ``mu_after``.

    Returns:
        ``(t (T,), states (T, NX))``.
    """
    car = default_vehicle()
    plant = dataclasses.replace(car, mu=mu).kernel()
    later = plant if mu_after is None else dataclasses.replace(car, mu=mu_after).kernel()
    amplitude = 0.6 * max(mu, mu_after or 0.0) * 9.81 * car.wheelbase / SPEED ** 2
    x = np.zeros(NX)
    x[IX_VX] = SPEED
    x[IX_TAU] = car.drag_torque(SPEED)
    work = np.empty((5, NX))
    n = round(duration / DT)
    t = np.arange(n + 1) * DT
    states = np.empty((n + 1, NX))
    states[0] = x
    for k in range(n):
        w = 2.0 * math.pi / period
        # steering rate that makes delta = amplitude sin(w (t - start)) after ``start``
        rate = amplitude * w * math.cos(w * (t[k] - start)) if t[k] >= start else 0.0
        u = np.array([rate, 0.0])
        p = plant if t[k] < switch else later
        integrate(states[k], u, 0.01, 5, TABLE, p, states[k + 1], work)
    return t, states


def run(estimator, t, states, noise=None, seed=0):
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(len(t)):
        x = states[k] if noise is None else states[k] + noise * rng.standard_normal(NX)
        estimator.observe(x, t[k])
        rows.append((estimator.mu, estimator.std, estimator.loaded))
    return np.array(rows)


def pacejka_shape(alpha, b=10.0, c=1.9, e=0.97):
    """F / (mu F_z) of eq:GA_model3, transcribed independently."""
    return -math.sin(c * math.atan(b * alpha + e * (math.atan(b * alpha) - b * alpha)))


def test_regressors_match_an_independent_transcription():
    car = default_vehicle()
    rng = np.random.default_rng(3)
    for _ in range(5):
        x0, x1 = (np.array([0.0, 0.3, 0.1, rng.uniform(3, 12), rng.normal(0, 0.3),
                            rng.normal(0, 0.3), rng.uniform(-0.3, 0.3), 100.0])
                  for _ in range(2))
        expected_lat, expected_yaw, loads = 0.0, 0.0, 0.0
        for x in (x0, x1):
            vx, vy, om, d = x[IX_VX], x[IX_VY], x[IX_OMEGA], x[IX_DELTA]
            v = vx + car.eps0 * math.exp(-vx)
            gf = pacejka_shape((vy + car.l_f * om) / v - d)
            gr = pacejka_shape((vy - car.l_r * om) / v)
            fz = car.m * 9.81 / 4.0
            expected_lat += DT / 2 * 2 * fz * (gr + gf * math.cos(d)) / car.m
            expected_yaw += DT / 2 * 2 * fz * (-gr * car.l_r + gf * car.l_f * math.cos(d)) / car.j
            loads += (abs(gf) + abs(gr)) / 4.0
        z_lat, phi_lat, z_yaw, phi_yaw, load = friction_regressors(
            x0, x1, DT, unit_friction(car.kernel()))
        assert phi_lat == pytest.approx(expected_lat, rel=1e-12)
        assert phi_yaw == pytest.approx(expected_yaw, rel=1e-12)
        assert load == pytest.approx(loads, rel=1e-12)
        assert z_yaw == x1[IX_OMEGA] - x0[IX_OMEGA]
        assert z_lat == pytest.approx(x1[IX_VY] - x0[IX_VY] + DT / 2 * (
            x0[IX_OMEGA] * x0[IX_VX] + x1[IX_OMEGA] * x1[IX_VX]), rel=1e-12)


@pytest.mark.parametrize("mu", [0.2, 0.35, 0.5, 0.9])
def test_recovers_a_known_mu_from_a_simulated_trajectory(mu):
    t, states = weave(mu)
    rows = run(FrictionEstimator(default_vehicle()), t, states)
    loaded = rows[:, 2] > 0
    assert loaded.any() and not loaded[t < 2.0].any()  # no update before the weave
    assert abs(rows[-1, 0] - mu) < 0.01
    assert settling_time(t, rows[:, 0], rows[:, 2], mu) < 3.0


def test_tracks_a_friction_that_drops_and_recovers():
    t, states = weave(0.7, duration=30.0, mu_after=0.3, switch=12.0)
    rows = run(FrictionEstimator(default_vehicle()), t, states)
    before, after = t < 12.0, t >= 12.0
    assert abs(rows[before][-1, 0] - 0.7) < 0.02
    after_loaded = after & (rows[:, 2] > 0)
    k0 = int(np.argmax(after_loaded))
    assert settling_time(t[k0:], rows[k0:, 0], rows[k0:, 2], 0.3) < 3.0
    assert abs(rows[-1, 0] - 0.3) < 0.01


def test_sensor_noise_leaves_the_estimate_close():
    t, states = weave(0.4, duration=30.0)
    noise = np.zeros(NX)
    noise[IX_VX], noise[IX_VY], noise[IX_OMEGA], noise[IX_DELTA] = 0.05, 0.02, 0.005, 1e-3
    rows = run(FrictionEstimator(default_vehicle()), t, states, noise=noise)
    late = t > 10.0
    assert np.sqrt(np.mean((rows[late, 0] - 0.4) ** 2)) < 0.05


def test_straight_driving_leaves_the_nominal_estimate_and_caps_its_variance():
    t, states = weave(0.3, duration=10.0, start=math.inf)
    est = FrictionEstimator(default_vehicle())
    rows = run(est, t, states)
    assert np.all(rows[:, 0] == 0.7) and not rows[:, 2].any() and est.n_updates == 0
    assert est.std == pytest.approx(FrictionEstimatorConfig().mu_std_initial)


def test_estimate_is_clamped_to_its_range():
    t, states = weave(0.5)
    cfg = FrictionEstimatorConfig(mu_min=0.6, mu_max=0.8)
    low = run(FrictionEstimator(default_vehicle(), cfg), t, states)
    assert low[:, 0].min() >= 0.6 and low[-1, 0] == 0.6
    cfg = FrictionEstimatorConfig(mu_min=0.1, mu_max=0.7)
    high = run(FrictionEstimator(default_vehicle(), cfg), *weave(0.9))
    assert high[:, 0].max() <= 0.7 and high[-1, 0] == 0.7


def test_frozen_estimate_stays_nominal():
    t, states = weave(0.3)
    est = FrictionEstimator(default_vehicle(), FrictionEstimatorConfig(freeze_estimate=True))
    rows = run(est, t, states)
    assert np.all(rows[:, 0] == 0.7) and est.n_updates == 0


def test_gaps_and_non_finite_states_are_skipped_and_reset_restores_the_start():
    t, states = weave(0.3)
    est = FrictionEstimator(default_vehicle())
    k = int(np.argmax(t >= 3.0))
    est.observe(states[k], t[k])
    est.observe(states[k + 10], t[k + 10])  # 0.5 s later: more than 4 control periods
    assert est.mu == 0.7 and not est.loaded
    bad = states[k + 11].copy()
    bad[IX_VY] = math.nan
    est.observe(bad, t[k + 11])
    est.observe(states[k + 12], t[k + 12])  # no valid previous state
    assert est.mu == 0.7
    est.observe(states[k + 13], t[k + 13])
    assert est.loaded and est.mu != 0.7
    est.reset()
    assert est.mu == 0.7 and est.n_updates == 0
    assert est.diagnostics() == {"mu_hat": 0.7, "mu_std": 0.3, "mu_loaded": 0.0,
                                 "mu_updates": 0.0}


def test_time_defaults_to_one_control_period_per_observation():
    t, states = weave(0.3)
    with_time = run(FrictionEstimator(default_vehicle()), t, states)
    est = FrictionEstimator(default_vehicle(), dt=DT)
    without = []
    for x in states:
        est.observe(x)
        without.append(est.mu)
    np.testing.assert_allclose(without, with_time[:, 0], rtol=0, atol=1e-12)


@pytest.mark.parametrize(("kw", "field"), [
    ({"mu_std_initial": 0.0}, "mu_std_initial"),
    ({"mu_min": -0.1}, "mu_min"),
    ({"mu_min": 0.5, "mu_max": 0.4}, "mu_max"),
    ({"lat_noise": 0.0}, "lat_noise"),
    ({"load_gate": 1.5}, "load_gate"),
    ({"mu_drift": math.nan}, "mu_drift"),
])
def test_config_validation_names_the_field(kw, field):
    with pytest.raises(ValueError, match=f"FrictionEstimatorConfig.{field}"):
        FrictionEstimatorConfig(**kw)


def test_nominal_mu_outside_the_range_is_refused():
    with pytest.raises(ValueError, match="nominal mu"):
        FrictionEstimator(default_vehicle(), FrictionEstimatorConfig(mu_max=0.5))


def test_settling_time_is_measured_from_the_first_loaded_period():
    t = np.arange(10) * 0.5
    loaded = np.array([0, 0, 1, 1, 1, 0, 1, 1, 1, 1], dtype=bool)
    mu_hat = np.array([0.7, 0.7, 0.5, 0.4, 0.32, 0.28, 0.36, 0.31, 0.3, 0.3])
    # outside the 0.05 band for the last time at index 6 (0.36): settled at index 7
    assert settling_time(t, mu_hat, loaded, 0.3) == pytest.approx(t[7] - t[2])
    assert math.isnan(settling_time(t, mu_hat, np.zeros(10, bool), 0.3))
    assert math.isnan(settling_time(t, np.full(10, 0.7), loaded, 0.3))
    assert settling_time(t, np.full(10, 0.3), loaded, 0.3) == 0.0
