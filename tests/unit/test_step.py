"""The env's fused control step: the status of a state and the non-finite guard."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ga_drive_env.cost import CostWeights, cost_params
from ga_drive_env.kernels.episode import EnvParams, StepParams, make_cars, make_world
from ga_drive_env.kernels.step import (
    COLLISION,
    LOSS_OF_CONTROL,
    MAX_SIDESLIP,
    OFF_ROAD,
    RUNNING,
    SIDESLIP_MIN_SPEED,
    control_step,
    status_of,
)
from ga_drive_env.reward import RewardWeights
from ga_drive_env.state import IX_PSI, IX_VX, IX_VY, IX_Y, NX
from ga_drive_env.vehicle import VehicleParams

HALF_WIDTH = 2.75
NO_GAPS = np.zeros(0)


@pytest.fixture(scope="module")
def road(make_straight_table):
    """A 1 km straight along +X: the road heading is 0 everywhere."""
    return make_straight_table(1000.0, 1001)


def state(y=0.0, psi=0.0, vx=8.0, vy=0.0):
    x = np.zeros(NX)
    x[IX_Y], x[IX_PSI], x[IX_VX], x[IX_VY] = y, psi, vx, vy
    return x


def moving_at_sideslip(beta, speed):
    """A state moving at ``speed`` [m/s] with body sideslip atan2(V_y, V_x) = ``beta``."""
    return state(vx=speed * math.cos(beta), vy=speed * math.sin(beta))


@pytest.mark.parametrize(("x", "expected"), [
    (state(), RUNNING),
    (state(y=HALF_WIDTH), RUNNING),  # on the edge is still on the road
    (state(y=-math.nextafter(HALF_WIDTH, 3.0)), OFF_ROAD),
    (state(psi=math.radians(89.0)), RUNNING),
    (state(psi=math.radians(91.0)), LOSS_OF_CONTROL),
    (state(psi=-math.radians(91.0)), LOSS_OF_CONTROL),
    (state(psi=4 * math.pi + 0.3), RUNNING),  # two turns ahead: the heading error is 0.3
    (moving_at_sideslip(MAX_SIDESLIP - 0.01, 8.0), RUNNING),
    (moving_at_sideslip(MAX_SIDESLIP + 0.01, 8.0), LOSS_OF_CONTROL),
    (moving_at_sideslip(-(MAX_SIDESLIP + 0.01), 8.0), LOSS_OF_CONTROL),
    (moving_at_sideslip(math.radians(80.0), 0.9 * SIDESLIP_MIN_SPEED), RUNNING),  # creeping
], ids=["centre", "edge", "past-edge", "heading-89", "heading-91", "heading-minus-91",
        "heading-wrapped", "sideslip-below", "sideslip-above", "sideslip-right", "slow-slide"])
def test_status_of_a_state_on_a_straight(road, x, expected):
    assert status_of(x, NO_GAPS, road, HALF_WIDTH) == expected


def test_status_puts_collision_before_off_road_before_loss_of_control(road):
    wild = state(y=3.0, psi=2.0)  # off the road and turned round
    assert status_of(wild, np.array([1.0, -0.01]), road, HALF_WIDTH) == COLLISION
    assert status_of(wild, np.array([1.0, 0.0]), road, HALF_WIDTH) == OFF_ROAD
    assert status_of(state(psi=2.0), np.array([0.0]), road, HALF_WIDTH) == LOSS_OF_CONTROL


def test_non_finite_plant_is_loss_of_control_and_keeps_the_last_state(road):
    """A NaN input rate makes the plant non-finite: the step reports loss of control and
    leaves the state of the start of the period, so nothing downstream sees NaN."""
    vehicle = VehicleParams()
    n = road.theta.shape[0]
    xy = np.column_stack((np.linspace(0.0, road.length, n), np.zeros(n)))
    cost = cost_params(CostWeights(), vehicle, (-1.75, 1.75))
    a, b = vehicle.semi_axes
    step = StepParams(mode=0, plant_dt=0.01, n_sub=5, period=0.05, half_width=HALF_WIDTH,
                      lap_distance=1e9, ego_a=a, ego_b=b, preview_spacing=1.0, n_preview=0,
                      n_obstacles_observed=0, obstacle_range=1.0)
    params = EnvParams(road, xy, vehicle.kernel(), cost, RewardWeights().kernel(
        "shaped", (-1.75, 1.75), vehicle.ddelta_max, vehicle.dtau_max), step)
    world = make_world(1, 0, 0)
    world.mu_base[0] = vehicle.mu
    cars = make_cars(1, 10)
    cars.v_refs[0] = 8.0
    cars.times[0] = 0.05
    x = cars.states[0]
    x[:] = state()
    before = x.copy()
    for u, expected in ((np.array([0.0, 0.0]), RUNNING), (np.array([math.nan, 0.0]),
                                                          LOSS_OF_CONTROL)):
        start = x.copy()
        cars.inputs[0] = u
        _, status = control_step(0, world, cars, params)
        assert status == expected
        assert np.isfinite(x).all()
    np.testing.assert_array_equal(x, start)  # the NaN period was undone
    assert x[0] > before[0]  # the finite period moved the car


def test_no_env_kernel_takes_more_than_twelve_parameters():
    """The env's state travels as named structures, not as argument chains."""
    import ast
    from pathlib import Path

    import ga_drive_env.kernels

    wide = []
    for path in sorted(Path(ga_drive_env.kernels.__file__).parent.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and any(
                    "njit" in ast.unparse(d) for d in node.decorator_list):
                if len(node.args.args) > 12:
                    wide.append(f"{path.name}::{node.name}")
    assert wide == []
