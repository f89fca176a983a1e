"""World-frame poses and clearances of the env, against the exact spline."""

from __future__ import annotations

import numpy as np
import pytest

from ga_drive_env.kernels.clearance import world_point


def test_world_point_matches_the_exact_spline_on_any_lap(urban_lap):
    """Table interpolation vs Track.to_global / heading: within 1 mm and 1e-3 rad."""
    table = urban_lap.table()
    xy = urban_lap.position(np.linspace(0.0, urban_lap.length, table.theta.shape[0]))
    rng = np.random.default_rng(6)
    s = np.concatenate((rng.uniform(-urban_lap.length, 3 * urban_lap.length, 300),
                        [0.0, -1e-12, urban_lap.length, 2 * urban_lap.length - 1e-9]))
    y = rng.uniform(-2.75, 2.75, s.shape[0])
    for si, yi in zip(s, y, strict=True):
        px, py, theta_c = world_point(xy, table, si, yi)
        np.testing.assert_allclose((px, py), urban_lap.to_global(si, yi), atol=1e-3)
        assert np.angle(np.exp(1j * (theta_c - urban_lap.heading(si)))) == pytest.approx(
            0.0, abs=1e-3)
