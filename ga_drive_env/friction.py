"""Friction that changes along the road: a base value and patches with linear transitions.

``EnvConfig.mu`` is a number (the whole road) or a :class:`FrictionProfile`: a wet patch, a
painted line, a shaded icy corner. :func:`write_friction` puts a profile into a car's row of
the env's world arrays; the plant evaluates it there at the start of each 0.01 s plant step
(``kernels/friction.py::road_friction``); planners never see it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ga_drive_env.checks import check_real

MU_MAX = 2.0
"""Largest friction accepted [-]."""


@dataclass(frozen=True)
class FrictionPatch:
    """Friction ``mu`` from ``s_start`` to ``s_end`` [m] along the road."""

    s_start: float
    s_end: float
    mu: float

    def __post_init__(self) -> None:
        o = "FrictionPatch"
        start = check_real(o, "s_start", self.s_start, 0.0)
        check_real(o, "s_end", self.s_end, start, low_open=True)
        check_real(o, "mu", self.mu, 0.0, MU_MAX, low_open=True)


@dataclass(frozen=True)
class FrictionProfile:
    """Friction along the road: ``base`` everywhere but on the patches.

    Each patch is entered and left through a linear ramp of ``transition`` metres centred on
    its ends; patches may not overlap (ramps included) nor cross s = 0.
    """

    base: float = 0.7
    """Friction away from the patches [-]."""
    patches: tuple[FrictionPatch, ...] = ()
    """The patches, in any order."""
    transition: float = 2.0
    """Length of the linear ramp at each end of a patch [m]."""

    def __post_init__(self) -> None:
        o = "FrictionProfile"
        check_real(o, "base", self.base, 0.0, MU_MAX, low_open=True)
        check_real(o, "transition", self.transition, 0.0, 100.0, low_open=True)
        if not isinstance(self.patches, (tuple, list)) or not all(
                isinstance(p, FrictionPatch) for p in self.patches):
            raise TypeError(f"{o}.patches must be a tuple of FrictionPatch, got {self.patches!r}")
        ordered = sorted(self.patches, key=lambda p: p.s_start)
        half = 0.5 * self.transition
        for p in ordered:
            if p.s_end - p.s_start < self.transition:
                raise ValueError(f"{o}: patch {p} is shorter than its two ramps "
                                 f"({self.transition:g} m)")
            if p.s_start - half < 0.0:
                raise ValueError(f"{o}: patch {p} starts its ramp before s = 0 "
                                 f"(s_start must be >= {half:g} m)")
        for a, b in zip(ordered, ordered[1:], strict=False):
            if b.s_start - half < a.s_end + half:
                raise ValueError(f"{o}: patches {a} and {b} overlap (ramps included)")

    @classmethod
    def from_data(cls, data: dict, where: str) -> FrictionProfile:
        """From ``{"base": mu, "patches": [[s_start, s_end, mu], ...], "transition": m}``."""
        allowed = {"base", "patches", "transition"}
        if not isinstance(data, dict) or set(data) - allowed:
            raise ValueError(f"{where}: a friction profile holds {sorted(allowed)}, got {data!r}")
        patches = tuple(FrictionPatch(*p) for p in data.get("patches", ()))
        return cls(base=data.get("base", 0.7), patches=patches,
                   transition=data.get("transition", 2.0))

    def check_on(self, length: float) -> None:
        """ValueError when a patch's ramp ends beyond the lap of ``length`` [m]."""
        for p in self.patches:
            if p.s_end + 0.5 * self.transition > length:
                raise ValueError(f"FrictionProfile: patch {p} ends its ramp beyond the lap "
                                 f"(s_end must be <= {length - 0.5 * self.transition:g} m)")

    def breakpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """(s [m], mu [-]) breakpoints of the piecewise linear profile (empty if uniform)."""
        half = 0.5 * self.transition
        s, mu = [], []
        for p in sorted(self.patches, key=lambda p: p.s_start):
            s += [p.s_start - half, p.s_start + half, p.s_end - half, p.s_end + half]
            mu += [self.base, p.mu, p.mu, self.base]
        return np.array(s, dtype=np.float64), np.array(mu, dtype=np.float64)

    def at(self, s) -> np.ndarray:
        """Friction at abscissae ``s`` in [0, L) [m] (vectorised, for figures and tests)."""
        s_b, mu_b = self.breakpoints()
        s = np.asarray(s, dtype=np.float64)
        if s_b.size == 0:
            return np.full(s.shape, self.base)
        return np.interp(s, s_b, mu_b, left=self.base, right=self.base)


def write_friction(profile: FrictionProfile, world, i: int) -> None:
    """Write ``profile`` as car ``i``'s road friction in ``world``.

    ``world`` is a :class:`~ga_drive_env.kernels.episode.World` with room for the profile's
    breakpoints.
    """
    s_b, mu_b = profile.breakpoints()
    b = s_b.shape[0]
    world.mu_base[i] = profile.base
    world.mu_s[i, :b] = s_b
    world.mu_values[i, :b] = mu_b
    world.n_breaks[i] = b


def parse_patches(text: str) -> tuple[FrictionPatch, ...]:
    """Patches from ``"S0-S1=MU,S0-S1=MU"`` (abscissae [m], friction [-]), e.g. a CLI option.

    Raises:
        ValueError: naming the malformed item and the expected form.
    """
    patches = []
    for item in text.split(","):
        span, eq, mu = item.strip().partition("=")
        start, dash, end = span.partition("-")
        try:
            if not (eq and dash):
                raise ValueError
            patches.append(FrictionPatch(float(start), float(end), float(mu)))
        except (TypeError, ValueError) as err:
            detail = f" ({err})" if str(err) else ""
            raise ValueError(f"friction patch {item.strip()!r} must read S_START-S_END=MU, e.g. "
                             f"200-235=0.3{detail}") from None
    return tuple(patches)
