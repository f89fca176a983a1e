"""The planners' model (RK4 at 0.06 s) against the plant (RK4 at 0.01 s) over a horizon.

Same equations and the same nominal friction on both sides; the planners' side
(:mod:`planners.kernels.planner_model`) adds the coarser step, its own sub-step rule, the
tabulated tyre and polynomial sines. Measured over the 2.4 s horizon (20 x 0.12 s) on the
cases below: at most 3.2 cm in s, 0.84 cm in y, 0.67 mrad in psi and 1.6 cm/s in V_x, all in
the 18 m/s full-braking case (it ends near 2.6 m/s, where the stiff tyres make the
sub-stepping switch within a step) and the same as with the plant's own kernels at 0.06 s;
next, the 4 m/s turn of radius 5.3 m: 0.45 mm in s, 0.65 mm in y (one sub-step per 0.06 s
where the plant's rule takes two); every other case stays below 0.05 mm. The asserted bounds
(5 cm, 2 cm, 2 mrad, 3 cm/s) are those worst figures rounded up: a regression in the model or
the sub-stepping shows, and 5 cm of prediction error on a 3.5 m corridor is harmless to the
planner.
"""

import math

import numpy as np
import pytest

from ga_drive_env.kernels.vehicle import rollout
from ga_drive_env.vehicle import VehicleParams
from planners.kernels.ga import candidate_inputs
from planners.kernels.planner_model import rollout as planner_rollout
from planners.kernels.planner_model import tyre_table

VP = VehicleParams().kernel()
TYRE = tyre_table(VP.b, VP.c, VP.e)
# bounds [m, m, rad, m/s] on |s|, |y|, |psi|, |V_x| errors over the horizon
BOUNDS = np.array([0.05, 0.02, 2e-3, 0.03])


STRAIGHT = None
"""Track radius of a case on a 2 km straight (any other radius [m] is a circle)."""
CASES = {
    "straight, 8 m/s, steering ramp": (STRAIGHT, 0.0, [0, 0, 0, 8, 0, 0, 0, 100],
                                       [0.02, 0.1, 0, 0]),
    "turn 1 radius, 8 m/s": (9.2, math.pi / 2, [0, 0, 0, 8, 0, 0.8, 0.25, 100],
                             [-0.01, 0.1, -50, 0]),
    "turn 2 radius, 4 m/s": (5.3, math.pi / 2, [0, 0, 0, 4, 0, 0.7, 0.4, 50],
                             [0.0, 0.05, 0, 200]),
    "18 m/s, full braking": (STRAIGHT, 0.0, [0, 0, 0, 18, 0, 0, 0, 0], [0.0, 0.05, 0, -5000]),
    "from rest, wheels steered": (STRAIGHT, 0.0, [0, 0, 0, 0, 0, 0, 0.4, 0], [0, 0, 0, 3000]),
}


def prediction_error(track, psi0, x0, genes):
    x0 = np.array(x0, dtype=float)
    x0[2] += psi0
    inputs = np.empty((20, 2))
    candidate_inputs(np.array(genes, dtype=float), 20, inputs)
    inputs = np.clip(inputs, [-1.0, -5000.0], [1.0, 5000.0])
    model = np.empty((21, 8))
    plant = np.empty((21, 8))
    work = np.empty((5, 8))
    planner_rollout(x0, inputs, 0.06, 2, track, VP, TYRE, model)  # 0.06 s, 2 per step
    rollout(x0, inputs, 0.01, 12, track, VP, plant, work)  # the plant: 0.01 s
    return np.abs(model - plant)[:, :4].max(axis=0), plant


@pytest.mark.parametrize("name", list(CASES))
def test_planner_model_tracks_the_plant_over_the_horizon(name, make_straight_table,
                                                        make_circle_table):
    radius, psi0, x0, genes = CASES[name]
    track = (make_straight_table(2000.0, 4001) if radius is STRAIGHT
             else make_circle_table(radius, 4001))
    error, plant = prediction_error(track, psi0, x0, genes)
    assert np.all(np.isfinite(plant))
    assert np.all(error < BOUNDS), f"{name}: errors {error} exceed {BOUNDS}"
