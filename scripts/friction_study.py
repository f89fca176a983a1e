"""The adaptive planners against their plain twins on slippery roads (docs/adaptive.md §3).

Each planner (``ga-mpc``, ``mppi``, with options) runs beside its ``-adaptive`` twin on the
friction scenario at every plant mu and over friction patches along the road (the
``wet_patch`` scenario; mu 0.2 from inside turn 2). Per seed the study reports how the
episode ended, the lap time, the largest |y| and, for the twin, how long its estimate took
to **settle** on each stretch of constant friction it drove: from its first loaded period on
the stretch until it stays within ``SETTLE_BAND`` of the stretch's friction up to the
stretch's end (:func:`planners.estimation.settling_time`). It writes ``table.md``,
``settle.csv``, ``config.json`` and the figures ``settling.png`` (the estimate entering
turn 1 on the friction sweep) and ``signals_<case>.png`` (seed 0 along the lap, estimate
panel against the plant's friction).

Examples:
    python -m scripts.friction_study --workers 2            # into docs/adaptive
    python -m scripts.friction_study --planners ga-mpc --mus 0.3 0.7 --seeds 0 --out /tmp/fs
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ga_drive_env.friction import FrictionPatch, FrictionProfile
from ga_drive_env.state import IX_S
from ga_drive_env.tracks.track import Track
from planners.estimation import settling_time
from planners.evaluation.episode import EpisodeResult, EvalConfig, evaluate
from planners.evaluation.plots import signals_vs_s
from planners.evaluation.provenance import command_line, machine_line, provenance
from planners.evaluation.report import md_row
from planners.registry import validate_policy_name

SETTLE_BAND = 0.05
"""Half width of the band the estimate must stay in to have settled [-]."""

ADAPTIVE_SUFFIX = "-adaptive"
"""A planner's twin with the online friction estimate is named planner + this."""


def adaptive_twin(planner: str) -> str:
    """The twin's name, options kept: ``mppi:n_iter=2`` -> ``mppi-adaptive:n_iter=2``."""
    name, colon, options = planner.partition(":")
    return f"{name}{ADAPTIVE_SUFFIX}{colon}{options}"


@dataclass(frozen=True)
class PatchCase:
    """Friction patches on the lap (None: the ``wet_patch`` scenario's own)."""

    name: str
    """Short name, for file names."""
    label: str
    """What the case is, for the tables."""
    patches: tuple[FrictionPatch, ...] | None = None


@dataclass(frozen=True)
class FrictionStudyConfig:
    """What the study runs; every episode at ``v_ref`` on the urban lap."""

    planners: tuple[str, ...] = ("ga-mpc", "mppi")
    """Plain planners; each runs beside :func:`adaptive_twin` of it."""
    mus: tuple[float, ...] = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7)
    """Plant frictions of the friction scenario [-]."""
    patch_cases: tuple[PatchCase, ...] = (
        PatchCase("wet_patch", "wet_patch scenario (mu 0.3 on s 200-235 and 345-380 m)"),
        PatchCase("turn2_mu0.2", "mu 0.2 on s 216-330 m (from inside turn 2)",
                  (FrictionPatch(216.0, 330.0, 0.2),)))
    """Patch layouts, driven on a dry (0.7) road."""
    seeds: tuple[int, ...] = (0, 1, 2)
    v_ref: float = 8.0
    """Reference speed [m/s]."""
    time_limit: float | None = None
    """Episode time limit [s]; None: the env's default."""
    workers: int = 1
    extra: dict = field(default_factory=dict, compare=False)
    """Free-form metadata for config.json (the command line)."""

    def __post_init__(self) -> None:
        if not self.planners:
            raise ValueError("FrictionStudyConfig.planners must name at least one planner")
        for planner in self.planners:
            if planner.partition(":")[0] not in ("ga-mpc", "mppi"):
                raise ValueError("FrictionStudyConfig.planners takes ga-mpc and mppi (each has "
                                 f"an -adaptive twin), got {planner!r}")
            validate_policy_name(planner)
            validate_policy_name(adaptive_twin(planner))

    @property
    def policies(self) -> tuple[str, ...]:
        """Every policy run, each planner followed by its twin."""
        return tuple(name for p in self.planners for name in (p, adaptive_twin(p)))

    def labels(self) -> dict[str, str]:
        """Case name -> what the case is, for the tables."""
        mus = ", ".join(f"{mu:g}" for mu in self.mus)
        return {"friction": f"friction scenario, plant mu {mus} everywhere",
                **{c.name: c.label for c in self.patch_cases}}

    def sweeps(self) -> list[tuple[str, EvalConfig]]:
        """(case name, evaluation) pairs: the friction sweep, then one per patch case."""
        common = {"policies": self.policies, "v_refs": (self.v_ref,), "seeds": self.seeds,
                  "time_limit": self.time_limit, "workers": self.workers, "record_plans": False}
        out = [("friction", EvalConfig(scenarios=("friction",), mus=self.mus, **common))]
        for case in self.patch_cases:
            scenario = "wet_patch" if case.patches is None else "lap"
            out.append((case.name, EvalConfig(scenarios=(scenario,), mus=(0.7,),
                                               friction_patches=case.patches, **common)))
        return out


@dataclass(frozen=True)
class Stretch:
    """A stretch of road of one friction, from ``s_start`` to ``s_end`` [m]."""

    s_start: float
    s_end: float
    mu: float


def stretches(profile: FrictionProfile) -> list[Stretch]:
    """The stretches of constant friction, split at the patch ends (the ramps' middles).

    The last stretch ends at infinity (the end of the lap).
    """
    out, s = [], 0.0
    for p in sorted(profile.patches, key=lambda p: p.s_start):
        out += [Stretch(s, p.s_start, profile.base), Stretch(p.s_start, p.s_end, p.mu)]
        s = p.s_end
    return out + [Stretch(s, math.inf, profile.base)]


def stretch_settle_times(result: EpisodeResult,
                         band: float = SETTLE_BAND) -> list[tuple[Stretch, float, int]]:
    """(stretch, settle time [s], loaded periods) on each stretch the episode drove on.

    The settle time is NaN where the tyres were never loaded on the stretch (0 loaded
    periods) or the estimate was outside the band at the stretch's end; the list is empty
    for a policy without an estimate.
    """
    d = result.diagnostics
    if "mu_hat" not in d:
        return []
    n = len(d["mu_hat"])  # the estimate behind the action at each state
    s, t = result.states[:n, IX_S], result.t[:n]
    out = []
    for stretch in stretches(result.spec.plant_friction()):
        on = (s >= stretch.s_start) & (s < stretch.s_end)
        if on.any():
            loaded = d["mu_loaded"][on] > 0
            out.append((stretch, settling_time(t[on], d["mu_hat"][on], loaded, stretch.mu, band),
                        int(np.count_nonzero(loaded))))
    return out


def study_rows(case: str, results: Sequence[EpisodeResult]) -> list[dict]:
    """One row per episode and stretch (one with empty stretch fields for a plain planner)."""
    rows = []
    for r in results:
        base = {"case": case, "policy": r.spec.policy, "plant_mu": r.spec.mu,
                "seed": r.spec.seed, "termination": r.termination,
                "lap_time_s": r.metrics["lap_time_s"], "max_abs_y_m": r.metrics["max_abs_y_m"]}
        settles = stretch_settle_times(r)
        if not settles:
            rows.append({**base, "s_start": "", "s_end": "", "stretch_mu": "",
                         "loaded_periods": "", "settle_s": ""})
        for stretch, settle, n_loaded in settles:
            rows.append({**base, "s_start": stretch.s_start, "s_end": stretch.s_end,
                         "stretch_mu": stretch.mu, "loaded_periods": n_loaded,
                         "settle_s": settle})
    return rows


def _per_seed(values: Sequence[float], fmt: str) -> str:
    return " / ".join("-" if not math.isfinite(v) else fmt.format(v) for v in values)


def _ends(rows: Sequence[dict]) -> str:
    ends = [r["termination"] for r in rows]
    if len(set(ends)) == 1:
        return ends[0]
    return ", ".join(f"{e} (seed {r['seed']})" for e, r in zip(ends, rows, strict=True))


def _settle_cell(row: dict | None) -> str:
    """A stretch's settle time, or why there is none."""
    if row is None:
        return "not reached"
    if row["loaded_periods"] == 0:
        return "unloaded"
    return "not settled" if math.isnan(row["settle_s"]) else f"{row['settle_s']:.2f}"


def _stretch_label(a: float, b: float, mu: float) -> str:
    to = "the end" if math.isinf(b) else f"{b:g} m"
    return f"s {a:g} m to {to}, mu {mu:g}"


def case_table(rows: Sequence[dict]) -> str:
    """Markdown: per policy and plant mu, end, lap, max |y| and settle times per seed.

    A stretch without a settle time says why: ``unloaded`` (the tyres were never loaded
    there), ``not settled`` (outside the band at its end) or ``not reached``.
    """
    episodes: dict[tuple, dict[int, dict]] = {}
    settles: dict[tuple, dict[tuple, dict[int, dict]]] = {}
    for row in rows:
        key = (row["policy"], row["plant_mu"])
        episodes.setdefault(key, {}).setdefault(row["seed"], row)
        if row["s_start"] != "":
            stretch = (row["s_start"], row["s_end"], row["stretch_mu"])
            settles.setdefault(key, {}).setdefault(stretch, {})[row["seed"]] = row
    lines = [md_row(["policy", "plant mu", "end", "lap [s]", "max |y| [m]", "settle [s]"]),
             "|---|---|---|---|---|---|"]
    for key, by_seed in episodes.items():
        eps = list(by_seed.values())
        per_stretch = settles.get(key, {})
        settle = "<br>".join(
            ("" if stretch[0] == 0.0 and math.isinf(stretch[1]) else
             f"{_stretch_label(*stretch)}: ")
            + " / ".join(_settle_cell(values.get(seed)) for seed in by_seed)
            for stretch, values in per_stretch.items())
        lines.append(md_row([key[0], f"{key[1]:g}", _ends(eps),
                             _per_seed([e["lap_time_s"] for e in eps], "{:.2f}"),
                             _per_seed([e["max_abs_y_m"] for e in eps], "{:.2f}"),
                             settle or "-"]))
    return "\n".join(lines)


def settling_figure(results: Sequence[EpisodeResult], window: tuple[float, float] = (-1.0, 5.0)):
    """The estimate against the time since its first loaded period, per twin, mu and seed."""
    from matplotlib.figure import Figure

    adaptive = sorted({r.spec.policy for r in results if "mu_hat" in r.diagnostics})
    fig = Figure(figsize=(6.0 * max(len(adaptive), 1), 4.2), dpi=110, layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, max(len(adaptive), 1), sharey=True))
    mus = sorted({r.spec.mu for r in results})
    colours = {mu: f"C{i}" for i, mu in enumerate(mus)}
    for ax, policy in zip(axes, adaptive, strict=False):
        for r in results:
            d = r.diagnostics
            if r.spec.policy != policy or not np.any(d["mu_loaded"] > 0):
                continue
            t = r.t[: len(d["mu_hat"])]
            since = t - t[int(np.argmax(d["mu_loaded"] > 0))]
            keep = (since >= window[0]) & (since <= window[1])
            ax.plot(since[keep], d["mu_hat"][keep], color=colours[r.spec.mu], lw=1.0)
        for mu in mus:
            ax.axhspan(mu - SETTLE_BAND, mu + SETTLE_BAND, color=colours[mu], alpha=0.12, lw=0)
            ax.axhline(mu, color=colours[mu], ls="--", lw=0.8, label=f"plant mu {mu:g}")
        ax.set_title(f"{policy}: every seed")
        ax.set_xlabel("time since the first loaded period [s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("friction estimate mu_hat [-]")
    axes[-1].legend(fontsize=8, loc="upper right")
    fig.suptitle(f"the estimate settling (bands: plant mu +- {SETTLE_BAND:g})")
    return fig


STUDY_COLUMNS = ("case", "policy", "plant_mu", "seed", "termination", "lap_time_s",
                 "max_abs_y_m", "s_start", "s_end", "stretch_mu", "loaded_periods", "settle_s")
"""Columns of settle.csv."""


def write_study(out_dir: Path, cases: Sequence[tuple[str, list[dict]]], labels: dict[str, str],
                figures: dict) -> list[Path]:
    """Write settle.csv, table.md (a table per case, headed by its label) and the figures.

    ``figures`` maps a file name (without .png) to a matplotlib Figure.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = out_dir / "settle.csv"
    with csv_path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=STUDY_COLUMNS)
        writer.writeheader()
        for _, rows in cases:
            writer.writerows(rows)
    table = out_dir / "table.md"
    table.write_text("\n\n".join(f"**{labels[case]}**\n\n{case_table(rows)}"
                                 for case, rows in cases) + "\n")
    written = [csv_path, table]
    for name, fig in figures.items():
        path = out_dir / f"{name}.png"
        fig.savefig(path)
        written.append(path)
    return written


def run_study(config: FrictionStudyConfig, progress: bool = True
              ) -> tuple[list[tuple[str, list[dict]]], dict[str, list[EpisodeResult]]]:
    """Run every sweep; (case, rows) pairs and each case's episodes.

    Raises:
        KeyboardInterrupt: on Ctrl-C (nothing is written).
        RuntimeError: when an episode failed.
    """
    cases, episodes = [], {}
    for case, sweep in config.sweeps():
        results = evaluate(sweep, progress)
        if results.interrupted:
            raise KeyboardInterrupt
        if results.failures:
            listed = "; ".join(str(f) for f in results.failures)
            raise RuntimeError(f"{len(results.failures)} episodes failed: {listed}")
        finished = list(results)
        cases.append((case, study_rows(case, finished)))
        episodes[case] = finished
    return cases, episodes


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    d = FrictionStudyConfig()
    p = argparse.ArgumentParser(prog="friction_study", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("docs/adaptive"),
                   help="output folder (default: docs/adaptive); must not exist")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    p.add_argument("--planners", nargs="+", default=list(d.planners),
                   help="ga-mpc and/or mppi, with options (ga-mpc:n_pop=100); each runs "
                        "beside its -adaptive twin with the same options")
    p.add_argument("--mus", nargs="+", type=float, default=list(d.mus),
                   help="plant frictions of the friction scenario")
    p.add_argument("--seeds", nargs="+", type=int, default=list(d.seeds))
    p.add_argument("--time-limit", type=float, help="episode time limit [s]")
    p.add_argument("--workers", type=int, default=1, help="processes per sweep")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.out.exists() and not args.overwrite:
        parser.error(f"--out {args.out} exists; pass --overwrite to replace it")
    command = command_line("scripts.friction_study", argv)
    try:
        config = FrictionStudyConfig(planners=tuple(args.planners), mus=tuple(args.mus),
                                     seeds=tuple(args.seeds), time_limit=args.time_limit,
                                     workers=args.workers,
                                     extra={"command": command, "machine": machine_line(),
                                            "provenance": provenance()})
        config.sweeps()  # each EvalConfig checks what an episode would reject
    except (TypeError, ValueError) as err:
        parser.error(str(err))
    try:
        cases, episodes = run_study(config, progress=not args.quiet)
    except KeyboardInterrupt:
        print("interrupted: nothing written", file=sys.stderr)
        return 130
    except RuntimeError as err:  # failed episodes, listed by configuration
        print(f"friction_study: {err}; nothing written", file=sys.stderr)
        return 1
    track = Track.urban_lap()
    figures = {"settling": settling_figure(episodes["friction"])}
    for case in config.patch_cases:
        first = [r for r in episodes[case.name] if r.spec.seed == config.seeds[0]]
        figures[f"signals_{case.name}"] = signals_vs_s(first, track, title=case.label)
    if args.out.exists():
        shutil.rmtree(args.out)
    files = write_study(args.out, cases, config.labels(), figures)
    config_path = args.out / "config.json"
    config_path.write_text(json.dumps({
        "planners": config.planners, "mus": config.mus, "seeds": config.seeds,
        "v_ref": config.v_ref, "time_limit": config.time_limit,
        "patch_cases": [{"label": c.label, "patches": None if c.patches is None else
                         [[p.s_start, p.s_end, p.mu] for p in c.patches]}
                        for c in config.patch_cases], **config.extra}, indent=2))
    print((args.out / "table.md").read_text())
    print(f"wrote {len(files) + 1} files to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
