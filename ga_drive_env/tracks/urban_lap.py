"""The shipped urban lap (docs/design.md §2.3, paper §V-A): design centreline, simulated survey.

The paper's GPS survey is not public, so the lap is reconstructed: a design centreline
(:func:`urban_lap_centreline`: four straights along a block, four turns of cosine curvature
ramps and circular arcs), a simulated log of one lap driven along it
(:func:`synthesise_survey`, fixed seed :data:`SURVEY_SEED`), and the CHS fitted to that log
by :meth:`ga_drive_env.tracks.track.Track.from_points`. ``scripts/make_track.py`` runs the three and
writes the CSV files that :meth:`ga_drive_env.tracks.track.Track.urban_lap` loads; nothing here runs
when the env starts.
"""

from __future__ import annotations

import math

import numpy as np

SURVEY_SEED = 2017
"""Default seed of :func:`synthesise_survey`."""
URBAN_LAP_VERTICES = ((152.0, 0.0), (152.0, 83.0), (5.0, 83.0), (0.0, 0.0))
"""Corners of the block [m], turn 1 first, where the straights' extensions meet. A
150 m x 81.1 m block gives 450 m with circular corners; the smoother corners here cut
more, so the block grows by 2 m to keep the lap at 450 m, and its top side is 5 m shorter
(turns 3 and 4 are 93.4 and 86.6 degrees) so that the straight into turn 1 is the longest."""
URBAN_LAP_RADII = (9.2, 5.3, 7.5, 6.5)
"""Smallest radius of each turn of the fitted spline, in driving order [m] (docs/design.md §2.3)."""
URBAN_LAP_DESIGN = ((9.46, 14.45), (5.48, 8.3), (7.79, 11.7), (6.62, 5.1))
"""Per turn: radius of the design centreline's arc [m] and length of each cosine ramp of
curvature into and out of it [m]. The radii sit 1-5 % above :data:`URBAN_LAP_RADII`
because a 4 m CHS fitted to a turn overshoots its curvature at a knot by about that much
(calibrated over survey seeds 0-7: turns 1 and 2 then fit within 3.5 % of target)."""


def urban_lap_centreline(spacing: float = 0.001) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The design centreline of the urban lap, counter-clockwise from s = 0.

    Straights along the sides of the :data:`URBAN_LAP_VERTICES` block join turns made of a
    cosine ramp of curvature (continuous kappa and d kappa/ds: a 4 m CHS follows it without
    the overshoot a clothoid's kinks cause), a circular arc and a ramp back
    (:data:`URBAN_LAP_DESIGN`). s = 0 is the start of the bottom straight, into turn 1.

    Returns:
        ``sigma`` (n,) arc length [m], ``xy`` (n, 2) [m], ``kappa`` (n,) [1/m].
    """
    vertices = np.array(URBAN_LAP_VERTICES)
    sides = vertices - np.roll(vertices, 1, axis=0)  # side i ends at vertex i
    heading = np.arctan2(sides[:, 1], sides[:, 0])
    turning = (np.roll(heading, -1) - heading) % (2.0 * math.pi)
    corners, t_in, t_out = [], [], []
    for (radius, ramp), phi in zip(URBAN_LAP_DESIGN, turning, strict=True):
        corner = ((ramp, 0.0, 1.0 / radius), (phi * radius - ramp, 1.0 / radius, 1.0 / radius),
                  (ramp, 1.0 / radius, 0.0))
        ex, ey = _integrate(corner, spacing)[1][-1]
        corners.append(corner)
        t_in.append(ex - ey / math.tan(phi))
        t_out.append(ey / math.sin(phi))
    pieces = []
    for i in range(4):
        pieces.append((float(np.hypot(*sides[i])) - t_out[i - 1] - t_in[i], 0.0, 0.0))
        pieces.extend(corners[i])
    sigma, xy, kappa = _integrate(pieces, spacing, heading[0])
    return sigma, xy + vertices[3] + t_out[3] * sides[0] / np.hypot(*sides[0]), kappa


def _integrate(pieces: list | tuple, spacing: float, theta0: float = 0.0
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Curve from (length [m], kappa_0, kappa_1 [1/m]) pieces, cosine ramps, from the origin."""
    bounds = np.concatenate(([0.0], np.cumsum([p[0] for p in pieces])))
    sigma = np.linspace(0.0, bounds[-1], int(math.ceil(bounds[-1] / spacing)) + 1)
    theta = np.zeros_like(sigma)
    kappa = np.zeros_like(sigma)
    for (n, k0, k1), a in zip(pieces, bounds[:-1], strict=True):
        sel = sigma >= a
        r = sigma[sel] - a
        r = np.minimum(r, n)
        kappa[sel] = k0 + (k1 - k0) * 0.5 * (1.0 - np.cos(math.pi * r / n))
        theta[sel] = theta0 + k0 * r + (k1 - k0) * 0.5 * (r - n / math.pi * np.sin(math.pi * r / n))
        theta0 += 0.5 * (k0 + k1) * n
    d = 0.5 * np.diff(sigma)[:, None] * (np.column_stack((np.cos(theta), np.sin(theta)))[1:]
                                         + np.column_stack((np.cos(theta), np.sin(theta)))[:-1])
    return sigma, np.vstack(([0.0, 0.0], np.cumsum(d, axis=0))), kappa


def synthesise_survey(seed: int = SURVEY_SEED, n_points: int = 12_000,
                      lateral_acc: float = 2.5, v_max: float = 8.0) -> np.ndarray:
    """A simulated GPS log (n_points, 2) [m] of one lap driven in the centre of the road.

    The car runs at ``min(v_max, sqrt(lateral_acc / |kappa|))``, logged at equal time steps
    (about 200 Hz for the defaults, as the paper's rig), starting at s = 0. Each point is the
    design centreline (:func:`urban_lap_centreline`) moved sideways by a smooth wander (three
    lap-periodic sines of 0.5-1.5 cm with wavelengths of 45-150 m) plus white noise
    (isotropic Gaussian, 1 cm per axis, truncated at the rig's 2 cm uncertainty).

    Args:
        seed: seed of the wander and noise.
        n_points: number of logged points.
        lateral_acc: lateral acceleration that sets the cornering speed [m/s^2].
        v_max: speed on the straights [m/s].
    """
    rng = np.random.default_rng(seed)
    sigma, xy, kappa = urban_lap_centreline()
    length = sigma[-1]
    speed = np.minimum(v_max, np.sqrt(lateral_acc / np.maximum(np.abs(kappa), 1e-9)))
    time = np.concatenate(([0.0], np.cumsum(np.diff(sigma) * 0.5 / speed[1:]
                                            + np.diff(sigma) * 0.5 / speed[:-1])))
    s = np.interp(np.arange(n_points) * time[-1] / n_points, time, sigma)
    pos = np.column_stack((np.interp(s, sigma, xy[:, 0]), np.interp(s, sigma, xy[:, 1])))
    grad = np.gradient(xy, sigma, axis=0)
    normal = np.column_stack((-np.interp(s, sigma, grad[:, 1]), np.interp(s, sigma, grad[:, 0])))
    normal /= np.hypot(*normal.T)[:, None]
    amp = rng.uniform(0.005, 0.015, 3)
    harmonic = rng.integers(3, 11, 3)
    phase = rng.uniform(0.0, 2.0 * math.pi, 3)
    wander = (amp * np.sin(2.0 * math.pi * harmonic * s[:, None] / length + phase)).sum(axis=1)
    noise = rng.normal(0.0, 0.01, (n_points, 2))
    while (bad := np.hypot(*noise.T) > 0.02).any():
        noise[bad] = rng.normal(0.0, 0.01, (int(bad.sum()), 2))
    return pos + wander[:, None] * normal + noise
