"""How far from the optimum of their own problem are GA-MPC and MPPI? (docs/optimality.md).

The study samples states from closed-loop runs, then, at each state, plans once with GA-MPC
and MPPI at several rollout budgets and solves the same problem with IPOPT
(:mod:`planners.nmpc`, the ``nmpc`` extra). Every plan is scored by one function,
:meth:`planners.problem.PlanningProblem.score`: its inputs clipped to the rate bounds,
rolled out by the planner model, L_tot by the cost kernel.

* **States.** Each :class:`StateSource` is one closed-loop episode of a policy (through
  :func:`planners.evaluation.episode.run_episode`); ``n_states`` states are drawn from its
  steps (optionally within an abscissa window) with the seeded generator. With each state
  the study keeps the policy's previous plan, the warm start a planner has in closed loop.
* **Warm starts.** Every planner starts from that previous plan as it would in closed loop:
  GA-MPC from its least-squares ramp as it is (its previous solution, eq:GA_prob2, not
  shifted by default), MPPI from the inputs shifted by the control period. So a budget's plan
  is what one ``act`` would return there.
* **Budgets** ``(N_pop, N_gen)``: GA-MPC runs ``N_pop x N_gen`` (``N_pop + (N_gen - 1)
  (N_pop - 1)`` rollouts, the elite carried over); MPPI one iteration of ``N_pop N_gen``
  samples, its own default structure (500 samples for the paper's 50 x 10). ``10 x 5`` is
  below :class:`planners.ga_mpc.GAConfig`'s minimum population of 12, so the study sets the
  kernel's settings directly: elite and 9 variational candidates, no crossover children.
* **Reference.** IPOPT from a cold start (zero inputs) and from the best GA-MPC plan of any
  budget; the better of the two is the reference cost. The same from the two starts with
  the inputs restricted to GA-MPC's ramps gives the ramp optimum: the best GA-MPC can do.
* **Times** are wall times of one plan call (numba kernels on ``threads`` threads, after
  compilation) and of the IPOPT solves (solver building excluded, reported apart).

Examples:
    python -m scripts.optimality_gap          # 6 runs x 8 states into docs/optimality/gap
    python -m scripts.optimality_gap --sources slow --out docs/optimality/slow
    python -m scripts.optimality_gap --states-per-source 2 --out /tmp/gap --overwrite
    python -m scripts.optimality_gap --mppi-temperature 0.005 --out docs/optimality/gap_mppi0.005
    python -m scripts.optimality_gap --retable docs/optimality/gap   # tables, figure again

Needs the ``nmpc`` extra (CasADi): ``pip install -e ".[nmpc]"``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from ga_drive_env import ENV_ID
from ga_drive_env.checks import check_positive
from ga_drive_env.kernels.chs import wrap_s
from ga_drive_env.state import IX_S, NU, NX, STATE_NAMES
from planners.base import Plan, SupportsPlan
from planners.context import PolicyContext
from planners.evaluation.episode import run_episode
from planners.evaluation.pool import set_numba_threads
from planners.ga_mpc import GAConfig
from planners.kernels.ga import N_KEPT, NG
from planners.kernels.ga import plan as ga_plan
from planners.mppi import MPPIConfig, mppi_plan, shift_inputs
from planners.problem import PlanningProblem
from planners.registry import make_policy

PAPER_BUDGET = (50, 10)
"""The paper's N_pop x N_gen."""
BUDGETS = ((10, 5), (25, 10), PAPER_BUDGET, (100, 20), (200, 40))
"""Budgets (N_pop, N_gen) of the study."""


@dataclass(frozen=True)
class StateSource:
    """One closed-loop episode the states are drawn from."""

    scenario: str
    """Scenario name."""
    v_ref: float
    """Reference speed [m/s]."""
    mu: float = 0.7
    """Plant friction [-]."""
    policy: str = "ga-mpc"
    """Policy driving the episode."""
    s_window: tuple[float, float] | None = None
    """Draw only states whose abscissa (wrapped to the lap) lies in this window [m]."""

    @property
    def label(self) -> str:
        """Short name, e.g. ``ga-mpc lap v=8 mu=0.7``."""
        window = "" if self.s_window is None else f" s={self.s_window[0]:g}-{self.s_window[1]:g}"
        return f"{self.policy} {self.scenario} v={self.v_ref:g} mu={self.mu:g}{window}"


DEFAULT_SOURCES = (StateSource("lap", 4.0), StateSource("lap", 8.0), StateSource("parked", 4.0),
                   StateSource("parked", 8.0), StateSource("traffic", 8.0),
                   StateSource("friction", 8.0, 0.4))
"""The closed-loop runs of the study: lap, parked, traffic and friction 0.4 under GA-MPC."""
SLOW_SOURCES = (StateSource("lap", 4.0, s_window=(195.0, 235.0)),
                StateSource("parked", 4.0, policy="mppi", s_window=(40.0, 100.0)),
                StateSource("lap", 4.0, policy="mppi"))
"""The 4 m/s behaviours of docs/optimality.md: GA-MPC in turn 2, MPPI behind the parked car
and on the lap."""
SOURCE_SETS = {"default": DEFAULT_SOURCES, "slow": SLOW_SOURCES}


@dataclass(frozen=True)
class GapStudyConfig:
    """Settings of the optimality-gap study."""

    sources: tuple[StateSource, ...] = DEFAULT_SOURCES
    """Closed-loop episodes the states come from."""
    states_per_source: int = 8
    """States drawn from each episode [-]."""
    budgets: tuple[tuple[int, int], ...] = BUDGETS
    """(N_pop, N_gen) of each budget."""
    seed: int = 0
    """Seeds the episodes, the draws of states and every planner's generator."""
    ipopt_max_iter: int = 500
    """IPOPT iterations per solve at most [-]."""
    ipopt_tol: float = 1e-8
    """IPOPT tolerance [-]."""
    threads: int = 1
    """numba threads of the GA-MPC and MPPI plans [-]."""
    mppi_temperature: float = MPPIConfig.temperature
    """lambda of the study's MPPI plans [-] (default: MPPI's own)."""
    extra: dict = field(default_factory=dict, compare=False)
    """Free-form metadata written to config.json."""

    def __post_init__(self) -> None:
        if not self.sources:
            raise ValueError("GapStudyConfig.sources must name at least one source")
        if self.states_per_source < 1:
            raise ValueError(f"GapStudyConfig.states_per_source must be >= 1, "
                             f"got {self.states_per_source}")
        check_positive("GapStudyConfig", "mppi_temperature", self.mppi_temperature)
        for n_pop, n_gen in self.budgets:
            if n_pop < N_KEPT or n_gen < 1:
                raise ValueError(f"GapStudyConfig.budgets: N_pop must be >= {N_KEPT} and "
                                 f"N_gen >= 1, got {n_pop}x{n_gen}")


@dataclass(frozen=True)
class SampledState:
    """A closed-loop state with what a planner knows there."""

    source: str
    step: int
    state: np.ndarray
    obstacles: np.ndarray
    v_ref: float
    previous: np.ndarray
    """(N, NU) the driving policy's previous plan (zeros before the first)."""
    dt: float
    """Control period [s]."""


class _Recorder:
    """A policy that records, before each action, the info and its previous plan."""

    def __init__(self, policy, n_steps: int) -> None:
        self.policy = policy
        self.zero = np.zeros((n_steps, NU))
        self.records: list[tuple[dict, np.ndarray]] = []

    def reset(self, *, seed: int | None = None) -> None:
        self.policy.reset(seed=seed)
        self.records = []

    @property
    def last_plan(self) -> Plan | None:
        return self.policy.last_plan if isinstance(self.policy, SupportsPlan) else None

    def act(self, obs: np.ndarray, info) -> np.ndarray:
        plan = self.last_plan
        usable = plan is not None and plan.inputs.shape == self.zero.shape
        previous = np.array(plan.inputs, dtype=float) if usable else self.zero.copy()
        self.records.append(({k: np.array(info[k]) for k in ("state", "obstacles", "v_ref")},
                             previous))
        return self.policy.act(obs, info)


def sample_states(config: GapStudyConfig, progress: bool = True) -> list[SampledState]:
    """Run each source's episode and draw ``states_per_source`` of its steps (seeded)."""
    rng = np.random.default_rng(config.seed)
    horizon = GAConfig()
    out = []
    for source in tqdm(config.sources, desc="closed-loop runs", disable=not progress):
        env = gym.make(ENV_ID, scenario=source.scenario, v_ref=source.v_ref, mu=source.mu)
        context = PolicyContext.from_env(env)
        recorder = _Recorder(make_policy(source.policy, context), horizon.n_steps)
        try:
            run_episode(env, recorder, config.seed, record_plans=False)
        finally:
            env.close()
        length = context.track.length
        steps = [i for i, (info, _) in enumerate(recorder.records)
                 if source.s_window is None
                 or source.s_window[0] <= wrap_s(float(info["state"][IX_S]), length)
                 <= source.s_window[1]]
        picked = np.sort(rng.choice(steps, size=min(config.states_per_source, len(steps)),
                                    replace=False))
        for i in picked:
            info, previous = recorder.records[i]
            out.append(SampledState(source.label, int(i), info["state"].astype(float),
                                    info["obstacles"].reshape(-1, 7).astype(float),
                                    float(info["v_ref"]), previous, context.dt))
    return out


def _ramp_genes(inputs: np.ndarray) -> np.ndarray:
    """GA genes [a_1, b_1, a_2, b_2] of the least-squares ramp through inputs (N, NU)."""
    n = inputs.shape[0]
    basis = np.column_stack((np.arange(n), np.ones(n)))
    coef = np.linalg.lstsq(basis, inputs, rcond=None)[0]
    return np.array([coef[0, 0], coef[1, 0], coef[0, 1], coef[1, 1]])


class _Planners:
    """GA-MPC and MPPI plan kernels and the IPOPT problem, on one planning problem."""

    def __init__(self, context: PolicyContext, config: GapStudyConfig) -> None:
        from planners.nmpc.problem import ShootingProblem, SolverSettings  # the nmpc extra

        self.cfg = GAConfig()
        self.mppi_temperature = config.mppi_temperature
        self.problem = PlanningProblem.from_context(context, self.cfg)
        self.solver = ShootingProblem(
            self.problem, SolverSettings(max_iter=config.ipopt_max_iter, tol=config.ipopt_tol))

    def ga(self, x: SampledState, n_pop: int, n_gen: int, seed: int):
        # GA-MPC's kernel settings at this budget; N_pop = 10 is below GAConfig's minimum of
        # 12 and leaves no crossover children: elite and 9 variational candidates, mutated
        g = self.cfg.kernel()._replace(n_pop=n_pop, n_gen=n_gen)
        n = self.problem.n_steps
        best, states, inputs = np.empty(NG), np.empty((n + 1, NX)), np.empty((n, NU))
        start = time.perf_counter()
        ga_plan(x.state, x.v_ref, x.obstacles, _ramp_genes(x.previous), g, self.problem.kernel,
                np.random.default_rng(seed), best, states, inputs, np.empty(n_gen),
                np.empty((0, n_pop, n, NU)))
        return inputs, time.perf_counter() - start

    def mppi(self, x: SampledState, n_samples: int, seed: int):
        m = MPPIConfig(n_samples=n_samples, temperature=self.mppi_temperature).kernel()
        nominal = np.empty_like(x.previous)
        shift_inputs(np.ascontiguousarray(x.previous), min(x.dt / self.problem.dt, 1.0),
                     nominal)
        start = time.perf_counter()
        mppi_plan(x.state, x.v_ref, x.obstacles, nominal, m, self.problem.kernel,
                  np.random.default_rng(seed), np.empty((self.problem.n_steps + 1, NX)),
                  np.empty(1))
        return nominal, time.perf_counter() - start


def _row(state_id, planner, budget, rollouts, cost, wall, **extra) -> dict:
    return {"state": state_id, "planner": planner, "budget": budget, "rollouts": rollouts,
            "cost": cost, "wall_time_s": wall, **extra}


def study_state(planners: _Planners, x: SampledState, state_id: int,
                config: GapStudyConfig) -> list[dict]:
    """Every plan of one state, scored: rows of (planner, budget, cost, ratio, wall time)."""
    p = planners.problem
    predictions = p.predictions(x.obstacles)
    rows = []
    ga_best, ga_best_cost = None, math.inf
    for n_pop, n_gen in config.budgets:
        seed = config.seed * 100_003 + state_id
        inputs, wall = planners.ga(x, n_pop, n_gen, seed)
        cost, _ = p.score(x.state, inputs, x.v_ref, predictions)
        rows.append(_row(state_id, "ga-mpc", f"{n_pop}x{n_gen}",
                         n_pop + (n_gen - 1) * (n_pop - 1), cost, wall))
        if cost < ga_best_cost:
            ga_best, ga_best_cost = inputs, cost
        inputs, wall = planners.mppi(x, n_pop * n_gen, seed)
        cost, _ = p.score(x.state, inputs, x.v_ref, predictions)
        rows.append(_row(state_id, "mppi", f"{n_pop}x{n_gen}", n_pop * n_gen, cost, wall))
    zero = np.zeros_like(x.previous)
    for ramp, name in ((False, "ipopt"), (True, "ipopt-ramp")):
        solves = [planners.solver.solve(x.state, x.obstacles, x.v_ref, guess, ramp=ramp)
                  for guess in (zero, ga_best)]
        for start, sol in zip(("cold", "from-ga"), solves, strict=True):
            rows.append(_row(state_id, f"{name}-{start}", "-", 0, sol.cost, sol.wall_time,
                             status=sol.status, iterations=sol.iterations,
                             objective=sol.objective))
        best = min(solves, key=lambda s: s.cost)
        # the ramp optimum can be no worse than a GA plan, which is a ramp
        cost = min(best.cost, ga_best_cost) if ramp else best.cost
        rows.append(_row(state_id, name, "-", 0, cost, sum(s.wall_time for s in solves)))
    reference = next(r["cost"] for r in rows if r["planner"] == "ipopt")
    for r in rows:
        r["ratio"] = r["cost"] / reference if reference > 0 else math.nan
    return rows


def run_study(config: GapStudyConfig, progress: bool = True
              ) -> tuple[list[SampledState], list[dict], dict]:
    """Sample the states, plan at every one; returns (states, cost rows, timing info)."""
    old_threads = set_numba_threads(config.threads)
    try:
        states = sample_states(config, progress)
        env = gym.make(ENV_ID)
        planners = _Planners(PolicyContext.from_env(env), config)
        env.close()
        if states:  # compile the plan kernels before anything is timed
            planners.ga(states[0], *PAPER_BUDGET, 0)
            planners.mppi(states[0], 20, 0)
        rows = []
        for i, x in enumerate(tqdm(states, desc="states", disable=not progress)):
            rows.extend(study_state(planners, x, i, config))
    finally:
        set_numba_threads(old_threads)
    return states, rows, {"ipopt_build_time_s": planners.solver.build_time}


def summary_table(rows: Sequence[dict], budgets=BUDGETS) -> list[dict]:
    """Median and p90 of cost / IPOPT cost and of the excess, and median wall time.

    One row per planner and budget; the excess is cost - IPOPT cost [-].
    """
    reference = {r["state"]: r["cost"] for r in rows if r["planner"] == "ipopt"}
    out = []
    keys = [("ga-mpc", f"{a}x{b}") for a, b in budgets] + [("mppi", f"{a}x{b}")
                                                           for a, b in budgets]
    keys += [("ipopt-ramp", "-"), ("ipopt-cold", "-"), ("ipopt-from-ga", "-"), ("ipopt", "-")]
    for planner, budget in keys:
        sel = [r for r in rows if r["planner"] == planner and r["budget"] == budget]
        if not sel:
            continue
        ratio = np.array([r["ratio"] for r in sel], dtype=float)
        excess = np.array([r["cost"] - reference[r["state"]] for r in sel], dtype=float)
        wall = np.array([r["wall_time_s"] for r in sel], dtype=float)
        out.append({"planner": planner, "budget": budget, "rollouts": sel[0]["rollouts"],
                    "n": len(sel), "median_ratio": float(np.nanmedian(ratio)),
                    "p90_ratio": float(np.nanpercentile(ratio, 90)),
                    "median_excess": float(np.median(excess)),
                    "p90_excess": float(np.percentile(excess, 90)),
                    "median_wall_ms": 1e3 * float(np.median(wall))})
    return out


def exceptions(rows: Sequence[dict], budget: tuple[int, int] = PAPER_BUDGET) -> list[dict]:
    """States where IPOPT's best plan scores worse than GA-MPC's at ``budget`` (the paper's)."""
    name = f"{budget[0]}x{budget[1]}"
    ga = {r["state"]: r["cost"] for r in rows if r["planner"] == "ga-mpc" and r["budget"] == name}
    return [{"state": r["state"], "ipopt": r["cost"], "ga": ga[r["state"]]}
            for r in rows if r["planner"] == "ipopt" and r["state"] in ga
            and r["cost"] > ga[r["state"]]]


def markdown(table: Sequence[dict]) -> str:
    """The summary table as Markdown."""
    lines = ["| planner | budget | rollouts | cost / IPOPT, median | p90 | excess, median | p90 "
             "| wall [ms], median |", "|---|---|---|---|---|---|---|---|"]
    for t in table:
        lines.append(f"| {t['planner']} | {t['budget']} | {t['rollouts'] or '-'} | "
                     f"{t['median_ratio']:.3f} | {t['p90_ratio']:.3f} | "
                     f"{t['median_excess']:.4f} | {t['p90_excess']:.4f} | "
                     f"{t['median_wall_ms']:.1f} |")
    return "\n".join(lines)


SOURCE_COLUMNS = (("ga-mpc", "50x10", "GA-MPC 50x10"), ("ga-mpc", "200x40", "GA-MPC 200x40"),
                  ("ipopt-ramp", "-", "ramp optimum"), ("mppi", "50x10", "MPPI 500"))
"""(planner, budget, header) of the per-run table's columns."""


def source_markdown(sources: Sequence[str], rows: Sequence[dict]) -> str:
    """Per closed-loop run: IPOPT's median cost and each column's median (max) cost / IPOPT.

    ``sources[i]`` is the run state ``i`` was sampled from (``SampledState.source``).
    """
    lines = ["| run | states | IPOPT cost, median | "
             + " | ".join(h for _, _, h in SOURCE_COLUMNS) + " |",
             "|---|---|---|" + "---|" * len(SOURCE_COLUMNS)]
    for source in dict.fromkeys(sources):
        ids = {i for i, s in enumerate(sources) if s == source}
        reference = [r["cost"] for r in rows if r["planner"] == "ipopt" and r["state"] in ids]
        cells = []
        for planner, budget, _ in SOURCE_COLUMNS:
            ratio = [r["ratio"] for r in rows if r["state"] in ids
                     and r["planner"] == planner and r["budget"] == budget]
            cells.append(f"{np.median(ratio):.3f} ({np.max(ratio):.3f})" if ratio else "-")
        lines.append(f"| {source} | {len(ids)} | {np.median(reference):.4f} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_gap(table: Sequence[dict], path: Path) -> Path:
    """Median and p90 gap (cost / IPOPT - 1) against rollouts and against wall time."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4), constrained_layout=True)
    axes = fig.subplots(1, 2, sharey=True)
    for planner, colour in (("ga-mpc", "C0"), ("mppi", "C1")):
        sel = [t for t in table if t["planner"] == planner]
        for ax, x in zip(axes, ([t["rollouts"] for t in sel],
                                [t["median_wall_ms"] for t in sel]), strict=True):
            ax.plot(x, [t["median_ratio"] - 1 for t in sel], "o-", color=colour,
                    label=f"{planner} median")
            ax.plot(x, [t["p90_ratio"] - 1 for t in sel], "s--", color=colour, alpha=0.6,
                    label=f"{planner} p90")
    for t in table:
        if t["planner"] in ("ipopt-ramp", "ipopt"):
            axes[1].axvline(t["median_wall_ms"], color="C2" if t["planner"] == "ipopt" else "C3",
                            ls=":", label=f"{t['planner']} median time")
            if t["planner"] == "ipopt-ramp":
                for ax in axes:
                    ax.axhline(t["median_ratio"] - 1, color="C3", ls="-.",
                               label="ramp optimum, median")
                    ax.axhline(t["p90_ratio"] - 1, color="C3", ls=":", alpha=0.6,
                               label="ramp optimum, p90")
    axes[0].set_xlabel("rollouts per plan")
    axes[1].set_xlabel("wall time per plan [ms]")
    axes[0].set_ylabel("cost / IPOPT cost - 1")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_yscale("symlog", linthresh=0.01)
        ax.set_ylim(bottom=0.0)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7, loc="center right")
    times = [(h, lab) for h, lab in zip(*axes[1].get_legend_handles_labels(), strict=True)
             if lab.endswith("median time")]
    axes[1].legend(*zip(*times, strict=True), fontsize=7, loc="lower right")
    fig.savefig(path, dpi=120)
    return path


def read_rows(path: Path) -> list[dict]:
    """The cost rows of a study's costs.csv, numbers parsed (for re-tabulating)."""
    kinds = {"state": int, "rollouts": int, "cost": float, "ratio": float,
             "wall_time_s": float}
    with path.open() as f:
        return [{k: kinds.get(k, str)(v) for k, v in r.items()} for r in csv.DictReader(f)]


def read_sources(path: Path) -> list[str]:
    """The source run of each state of a study's states.csv, in state order."""
    with path.open() as f:
        return [r["source"] for r in sorted(csv.DictReader(f), key=lambda r: int(r["state"]))]


def write_tables(out: Path, sources: Sequence[str], rows: Sequence[dict],
                 budgets=BUDGETS) -> list[Path]:
    """table.md (the summary and the per-run tables) and gap.png of a study's rows."""
    table = summary_table(rows, budgets)
    path = out / "table.md"
    path.write_text(markdown(table) + "\n\nBy run, median (max) of cost / IPOPT:\n\n"
                    + source_markdown(sources, rows) + "\n")
    return [path, plot_gap(table, out / "gap.png")]


def write_study(out: Path, config: GapStudyConfig, states: Sequence[SampledState],
                rows: Sequence[dict], info: dict) -> list[Path]:
    """Write states.csv, costs.csv, summary.json, config.json, table.md and gap.png."""
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "states.csv", out / "costs.csv", out / "summary.json", out / "config.json"]
    with files[0].open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["state", "source", "step", *STATE_NAMES, "v_ref", "n_obstacles"])
        for i, x in enumerate(states):
            w.writerow([i, x.source, x.step, *x.state.tolist(), x.v_ref, x.obstacles.shape[0]])
    columns = ["state", "planner", "budget", "rollouts", "cost", "ratio", "wall_time_s",
               "status", "iterations", "objective"]
    with files[1].open("w", newline="") as f:
        w = csv.DictWriter(f, columns, restval="")
        w.writeheader()
        w.writerows(rows)
    files[2].write_text(json.dumps({"table": summary_table(rows, config.budgets),
                                    "n_states": len(states), "exceptions": exceptions(rows),
                                    **info}, indent=2))
    files[3].write_text(json.dumps(asdict(config), indent=2, default=str))
    return files + write_tables(out, [x.source for x in states], rows, config.budgets)


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    p = argparse.ArgumentParser(prog="optimality_gap", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("docs/optimality/gap"),
                   help="output folder (default: docs/optimality/gap); must not exist")
    p.add_argument("--retable", type=Path, metavar="DIR",
                   help="run nothing: write table.md and gap.png of DIR again from its "
                        "costs.csv and states.csv")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    p.add_argument("--sources", choices=sorted(SOURCE_SETS), default="default",
                   help="closed-loop runs the states come from (default: lap, parked, "
                        "traffic, friction 0.4 under GA-MPC; slow: the 4 m/s behaviours)")
    p.add_argument("--states-per-source", type=int, default=8, help="states per run")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--ipopt-max-iter", type=int, default=500)
    p.add_argument("--mppi-temperature", type=float, default=GapStudyConfig.mppi_temperature,
                   help="lambda of the MPPI plans (default: MPPI's own, %(default)g)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.retable is not None:
        costs, states = args.retable / "costs.csv", args.retable / "states.csv"
        if not (costs.is_file() and states.is_file()):
            parser.error(f"--retable {args.retable} needs a study's costs.csv and states.csv")
        config_path = args.retable / "config.json"  # the study's budgets, if it kept them
        budgets = ([tuple(b) for b in json.loads(config_path.read_text())["budgets"]]
                   if config_path.is_file() else BUDGETS)
        files = write_tables(args.retable, read_sources(states), read_rows(costs), budgets)
        print(files[0].read_text())
        print(f"wrote {len(files)} files to {args.retable}")
        return 0
    if args.out.exists() and not args.overwrite:
        parser.error(f"--out {args.out} exists; pass --overwrite to replace it")
    try:
        config = GapStudyConfig(sources=SOURCE_SETS[args.sources],
                                states_per_source=args.states_per_source, seed=args.seed,
                                ipopt_max_iter=args.ipopt_max_iter,
                                mppi_temperature=args.mppi_temperature,
                                extra={"sources": args.sources})
    except ValueError as err:
        parser.error(str(err))
    try:
        import casadi  # noqa: F401
    except ImportError:
        print("optimality_gap: error: needs CasADi, pip install -e '.[nmpc]'", file=sys.stderr)
        return 2
    states, rows, info = run_study(config, progress=not args.quiet)
    if args.out.exists():
        shutil.rmtree(args.out)
    files = write_study(args.out, config, states, rows, info)
    print(markdown(summary_table(rows, config.budgets)))
    bad = exceptions(rows)
    print(f"\nIPOPT worse than the paper-budget GA-MPC on {len(bad)} of {len(states)} states")
    print(f"wrote {len(files)} files to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
