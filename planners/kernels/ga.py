"""Genetic algorithm of the paper's §IV as numba kernels: operators and one ``plan`` call.

| symbol    | meaning                                                 | unit         | label       |
|-----------|---------------------------------------------------------|--------------|-------------|
| genes     | [a_1, b_1, a_2, b_2] of one candidate                   | SI, per step | eq:GA_prob2 |
| u_j(i)    | a_j i + b_j, i = 0..N-1; the applied input is b         | rad/s, N m/s | eq:GA_prob9 |
| lim_j     | limit of the random initial inputs                      | rad/s, N m/s | eq:GA_prob3 |
| var       | relative variation of b, 9 variational candidates       | -            | fig:GA_2    |
| fitness   | 1 / L_tot, zero for a non-finite cost                   | -            | eq:GA_prob4 |
| width     | fitness_i / fitness_tot, roulette slice                 | -            | eq:GA_prob6 |
| alpha_x   | crossover weight, uniform in [0, 1], one per gene       | -            | eq:GA_prob7 |
| beta_x    | mutation draw, uniform in [0, 1]; mutate if >= beta_th  | -            | eq:GA_prob8 |
| alpha_mut | mutation factor, uniform in [-range, range]             | -            | eq:GA_prob8 |

Population layout: ``(P, NG)`` float64, one row of genes per candidate. Row 0 is the elite
(the previous solution in the first generation), rows 1..9 the variational candidates
``b_1 (1 + f_1), b_2 (1 + f_2)`` for ``f_1, f_2 in (-var, 0, +var)`` (row 1 + 3 i_1 + i_2),
the rest random (first generation) or crossover children.

Readings of the paper, where it is ambiguous:

* eq:GA_prob3: ``k in [1;1]`` is read as ``k in [-1, 1]``, drawn independently for ``b`` and
  ``a``. Its ``a = k lim - b/(N dt)`` mixes units (``a`` multiplies the step index ``i``); we
  use the consistent reading ``a = (k_a lim - b) / (N - 1)``: the input ramps from ``b`` now to
  ``k_a lim`` at the horizon's last step, so every random input lies within ``[-lim, lim]``.
* eq:GA_prob2 counts ``i = 1..N`` but eq:GA_prob9 ``i = 0..N-1`` and the applied input is
  ``b``; we use ``i = 0..N-1`` throughout.
* The paper mutates every candidate but the elite, variational ones included; so do we.
* The elite's cost is carried over instead of re-evaluated (the rollout is deterministic), so
  a plan costs ``n_pop + (n_gen - 1) (n_pop - 1)`` rollouts.

Randomness: every draw is made serially from the ``np.random.Generator`` argument, in a fixed
order; only the (draw-free) evaluation runs in parallel over candidates. A plan is therefore
identical for a seed whatever the thread count.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from ga_drive_env.kernels.cost import predict_obstacles
from ga_drive_env.kernels.obstacles import NO
from ga_drive_env.state import (
    IU_DDELTA,
    IU_DTAU,
    NU,
)
from planners.kernels.planner_model import rollout
from planners.kernels.population import evaluate_population

IG_A1 = 0
IG_B1 = 1
IG_A2 = 2
IG_B2 = 3
NG = 4
"""Genes per candidate: slope and offset of each input (eq:GA_prob2)."""
N_VARIATIONAL = 9
"""Variational candidates around the previous or best solution, 3^2 (sec:GA_init_popul)."""
N_KEPT = 1 + N_VARIATIONAL
"""Rows of a new population that are not crossover children: elite + variational."""


class GAKernelParams(NamedTuple):
    """Settings of one GA plan, for kernels (see :class:`planners.ga_mpc.GAConfig`).

    The horizon and the model's steps are the problem's
    (:class:`planners.kernels.problem.ProblemKernelParams`).

    Attributes:
        n_pop: population size [-].
        n_gen: generations, each one evaluated population [-].
        var: relative variation of b in the variational candidates [-].
        mut_threshold: beta_th of eq:GA_prob8 [-].
        mut_range: alpha_mut drawn in [-mut_range, mut_range] [-].
        add_mut: additive mutation, a fraction of lim (b) or lim / (N - 1) (a); 0 is off [-].
        lim_u1: steering-rate limit of eq:GA_prob3 [rad/s].
        lim_u2: torque-rate limit of eq:GA_prob3 [N m/s].
    """

    n_pop: int
    n_gen: int
    var: float
    mut_threshold: float
    mut_range: float
    add_mut: float
    lim_u1: float
    lim_u2: float


@njit(cache=True)
def candidate_inputs(genes, n_steps, out):
    """Inputs u_j(i) = a_j i + b_j, i = 0..N-1 (eq:GA_prob9), not clipped.

    Args:
        genes: (NG,) one candidate.
        n_steps: N.
        out: (N, NU) written with the inputs [rad/s, N m/s].
    """
    for i in range(n_steps):
        out[i, IU_DDELTA] = genes[IG_A1] * i + genes[IG_B1]
        out[i, IU_DTAU] = genes[IG_A2] * i + genes[IG_B2]


@njit(cache=True)
def variational(center, var, out):
    """The 9 candidates with b scaled by (1 + {-var, 0, +var}) each, a kept (fig:GA_2).

    Args:
        center: (NG,) previous or best genes.
        var: relative variation [-].
        out: (9, NG) written, row ``3 i_1 + i_2`` with factors ``(i_1 - 1) var, (i_2 - 1) var``.
    """
    for i1 in range(3):
        for i2 in range(3):
            row = out[3 * i1 + i2]
            row[IG_A1] = center[IG_A1]
            row[IG_B1] = center[IG_B1] * (1.0 + (i1 - 1) * var)
            row[IG_A2] = center[IG_A2]
            row[IG_B2] = center[IG_B2] * (1.0 + (i2 - 1) * var)


@njit(cache=True)
def random_candidate(lim_u1, lim_u2, n_steps, rng, out):
    """One random candidate of eq:GA_prob3 (our reading, see the module docstring).

    Draws, in order: k_b1, k_a1, k_b2, k_a2, each uniform in [-1, 1].
    """
    span = max(n_steps - 1, 1)
    b1 = (2.0 * rng.random() - 1.0) * lim_u1
    out[IG_B1] = b1
    out[IG_A1] = ((2.0 * rng.random() - 1.0) * lim_u1 - b1) / span
    b2 = (2.0 * rng.random() - 1.0) * lim_u2
    out[IG_B2] = b2
    out[IG_A2] = ((2.0 * rng.random() - 1.0) * lim_u2 - b2) / span


@njit(cache=True)
def initial_population(previous, g, n_steps, rng, out):
    """Previous solution, its 9 variational candidates, then random ones (sec:GA_init_popul).

    Args:
        previous: (NG,) the solution of the previous plan (zeros at the first plan).
        g: :class:`GAKernelParams`.
        n_steps: horizon N.
        rng: ``np.random.Generator``.
        out: (P, NG) written with the population.
    """
    out[0] = previous
    variational(previous, g.var, out[1:N_KEPT])
    for j in range(N_KEPT, out.shape[0]):
        random_candidate(g.lim_u1, g.lim_u2, n_steps, rng, out[j])


@njit(cache=True)
def fitness_of(costs, out):
    """fitness_i = 1 / L_tot (eq:GA_prob4); zero for a non-finite or non-positive cost."""
    for j in range(costs.shape[0]):
        c = costs[j]
        out[j] = 1.0 / c if (math.isfinite(c) and c > 0.0) else 0.0


@njit(cache=True)
def roulette_select(fitness, rng, out):
    """Roulette-wheel selection (eq:GA_prob6): index j with probability fitness_j / total.

    One uniform draw per selection; uniform over all candidates if no fitness is positive.

    Args:
        fitness: (P,) fitness values, >= 0.
        rng: ``np.random.Generator``.
        out: (M,) int64, written with the selected indices.
    """
    n = fitness.shape[0]
    cumulative = np.empty(n)
    total = 0.0
    for j in range(n):
        total += fitness[j]
        cumulative[j] = total
    for m in range(out.shape[0]):
        r = rng.random()
        if not (total > 0.0 and math.isfinite(total)):
            out[m] = min(int(r * n), n - 1)
            continue
        target = r * total
        lo = 0
        hi = n - 1
        while lo < hi:  # first j with cumulative[j] > target
            mid = (lo + hi) // 2
            if cumulative[mid] > target:
                hi = mid
            else:
                lo = mid + 1
        out[m] = lo


@njit(cache=True)
def crossover(parent1, parent2, rng, child1, child2):
    """Continuous crossover (eq:GA_prob7), one alpha_x in [0, 1] per gene.

    x_new1 = alpha x_old1 + (1 - alpha) x_old2, x_new2 = (1 - alpha) x_old1 + alpha x_old2.
    Both children (NG,) are written; pass scratch as ``child2`` when only one is needed.
    """
    for k in range(NG):
        alpha = rng.random()
        x1 = parent1[k]
        x2 = parent2[k]
        child1[k] = alpha * x1 + (1.0 - alpha) * x2
        child2[k] = (1.0 - alpha) * x1 + alpha * x2


@njit(cache=True)
def mutate(genes, g, n_steps, rng):
    """Multiplicative mutation above a threshold (eq:GA_prob8), in place.

    For each gene: draw beta in [0, 1]; if ``beta >= beta_th`` draw alpha_mut in
    [-range, range] and set ``x = (1 + alpha_mut) x``. With ``g.add_mut > 0`` a mutated gene
    also moves by ``add_mut * scale * U(-1, 1)`` (one more draw), scale = lim for b and
    lim / (N - 1) for a (N = ``n_steps``), so a gene at zero can leave zero (the
    multiplicative rule cannot).
    """
    span = max(n_steps - 1, 1)
    for k in range(NG):
        if rng.random() >= g.mut_threshold:
            alpha_mut = (2.0 * rng.random() - 1.0) * g.mut_range
            genes[k] = (1.0 + alpha_mut) * genes[k]
            if g.add_mut > 0.0:
                lim = g.lim_u1 if k < IG_A2 else g.lim_u2
                scale = lim / span if (k == IG_A1 or k == IG_A2) else lim
                genes[k] += g.add_mut * scale * (2.0 * rng.random() - 1.0)


@njit(cache=True)
def best_index(costs):
    """Index of the lowest finite cost (0 if none is finite)."""
    best = 0
    best_cost = math.inf
    for j in range(costs.shape[0]):
        if costs[j] < best_cost:  # False for NaN
            best_cost = costs[j]
            best = j
    return best


@njit(cache=True)
def next_generation(genes, costs, g, n_steps, rng, out):
    """Selection, crossover with elitism, mutation: the population of the next generation.

    Row 0 of ``out`` is the best of ``genes`` (elitism), rows 1..9 its variational candidates,
    the rest crossover children of roulette-selected parent pairs; then every row but the
    elite is mutated. Draw order: all selections, then crossovers, then mutations.

    Args:
        genes: (P, NG) current population.
        costs: (P,) their L_tot (non-finite allowed).
        g: :class:`GAKernelParams`.
        n_steps: horizon N.
        rng: ``np.random.Generator``.
        out: (P, NG) written with the new population (must not alias ``genes``).
    """
    n_pop = genes.shape[0]
    fitness = np.empty(n_pop)
    fitness_of(costs, fitness)
    best = best_index(costs)
    out[0] = genes[best]  # elitism
    variational(genes[best], g.var, out[1:N_KEPT])
    n_children = n_pop - N_KEPT
    n_pairs = (n_children + 1) // 2
    parents = np.empty(2 * n_pairs, dtype=np.int64)
    roulette_select(fitness, rng, parents)
    spare = np.empty(NG)
    for m in range(n_pairs):
        row = N_KEPT + 2 * m
        second = out[row + 1] if row + 1 < n_pop else spare
        crossover(genes[parents[2 * m]], genes[parents[2 * m + 1]], rng, out[row], second)
    for j in range(1, n_pop):
        mutate(out[j], g, n_steps, rng)


@njit(cache=True)
def population_inputs(genes, n_steps, out):
    """Inputs (P, N, NU) of every candidate of ``genes`` (P, NG) (eq:GA_prob9)."""
    for j in range(genes.shape[0]):
        candidate_inputs(genes[j], n_steps, out[j])


@njit(cache=True)
def plan(x0, v_ref, obstacles, previous, g, problem, rng, best, states, inputs, history,
         recorded):
    """One GA-MPC plan: all generations in one call (paper §IV).

    Args:
        x0: (NX,) current state.
        v_ref: reference speed [m/s].
        obstacles: (K, NO) latest obstacle measurement.
        previous: (NG,) previous solution (zeros at the first plan).
        g: :class:`GAKernelParams`.
        problem: :class:`planners.kernels.problem.ProblemKernelParams` (model at the
            planner's friction, cost, horizon N of ``cost.dt``).
        rng: ``np.random.Generator``; advanced by the plan.
        best: (NG,) written with the best genes.
        states: (N + 1, NX) written with the best candidate's predicted states.
        inputs: (N, NU) written with its inputs, clipped to the rate bounds [rad/s, N m/s].
        history: (n_gen,) written with the best L_tot of each generation (non-increasing).
        recorded: (n_gen, P, N, NU) written with each generation's candidate inputs, or
            (0, P, N, NU) to record nothing (the benchmark replays them to time the rollouts
            alone).

    Returns:
        ``(best_cost, n_nonfinite)``: L_tot of ``best`` and how many evaluated candidates had a
        non-finite cost.
    """
    n = problem.n_steps
    track, vp, tyre, cp = problem.track, problem.vehicle, problem.tyre, problem.cost
    predictions = np.empty((n + 1, obstacles.shape[0], NO))
    predict_obstacles(obstacles, n, cp.dt, track.length, predictions)
    genes = np.empty((g.n_pop, NG))
    scratch = np.empty((g.n_pop, NG))
    pop_inputs = np.empty((g.n_pop, n, NU))
    costs = np.empty(g.n_pop)
    initial_population(previous, g, n, rng, genes)
    n_nonfinite = 0
    for gen in range(g.n_gen):
        population_inputs(genes, n, pop_inputs)
        if recorded.shape[0] > 0:
            recorded[gen] = pop_inputs
        first = 0 if gen == 0 else 1  # the elite's cost carries over
        evaluate_population(x0, pop_inputs, first, v_ref, predictions, problem.model_dt,
                            problem.n_sub, track, vp, tyre, cp, costs)
        for j in range(first, g.n_pop):
            if not math.isfinite(costs[j]):
                n_nonfinite += 1
        k = best_index(costs)
        history[gen] = costs[k]
        if gen + 1 < g.n_gen:
            next_generation(genes, costs, g, n, rng, scratch)
            best_cost = costs[k]
            genes, scratch = scratch, genes
            costs[0] = best_cost
    k = best_index(costs)
    best[:] = genes[k]
    candidate_inputs(best, n, inputs)
    for i in range(n):
        inputs[i, IU_DDELTA] = min(max(inputs[i, IU_DDELTA], cp.ddelta_min), cp.ddelta_max)
        inputs[i, IU_DTAU] = min(max(inputs[i, IU_DTAU], cp.dtau_min), cp.dtau_max)
    if np.all(np.isfinite(x0)):
        # The plan's states: interval boundaries of the same model steps as the evaluation.
        rollout(x0, inputs, problem.model_dt, problem.n_sub, track, vp, tyre, states)
    else:
        states[:] = np.nan
    return costs[k], n_nonfinite
