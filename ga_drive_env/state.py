"""State and input layout of the single-track model (paper eq:GA_model2).

| index      | symbol | meaning                                   | unit  |
|------------|--------|-------------------------------------------|-------|
| IX_S       | s      | curvilinear abscissa along the centreline | m     |
| IX_Y       | y      | lateral offset, positive to the left      | m     |
| IX_PSI     | psi    | absolute (world-frame) heading            | rad   |
| IX_VX      | V_x    | longitudinal speed, body frame            | m/s   |
| IX_VY      | V_y    | lateral speed, body frame                 | m/s   |
| IX_OMEGA   | omega  | yaw rate                                  | rad/s |
| IX_DELTA   | delta  | front-wheel steering angle                | rad   |
| IX_TAU     | tau    | torque on each rear wheel                 | N m   |
| IU_DDELTA  | u_1    | steering rate d(delta)/dt                 | rad/s |
| IU_DTAU    | u_2    | torque rate d(tau)/dt                     | N m/s |

Numba freezes module-level integers at compile time, so kernels index ``x[IX_VX]``.
``s`` is never wrapped in the state: it grows lap after lap, and only track look-ups wrap it.
"""

from __future__ import annotations

IX_S = 0
IX_Y = 1
IX_PSI = 2
IX_VX = 3
IX_VY = 4
IX_OMEGA = 5
IX_DELTA = 6
IX_TAU = 7
NX = 8

IU_DDELTA = 0
IU_DTAU = 1
NU = 2

STATE_NAMES = ("s", "y", "psi", "vx", "vy", "omega", "delta", "tau")
STATE_UNITS = ("m", "m", "rad", "m/s", "m/s", "rad/s", "rad", "N m")
INPUT_NAMES = ("ddelta", "dtau")
INPUT_UNITS = ("rad/s", "N m/s")
