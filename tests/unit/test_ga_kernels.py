"""GA operators of paper §IV (eq:GA_prob3..eq:GA_prob8) and the one-call plan kernel."""

import math

import numba
import numpy as np
import pytest

from ga_drive_env.cost import CostWeights, cost_params
from ga_drive_env.kernels.cost import predict_obstacles, trajectory_cost
from ga_drive_env.kernels.obstacles import NO
from ga_drive_env.vehicle import VehicleParams
from planners.ga_mpc import GAConfig
from planners.kernels.ga import (
    N_KEPT,
    NG,
    candidate_inputs,
    crossover,
    fitness_of,
    initial_population,
    mutate,
    next_generation,
    plan,
    population_inputs,
    roulette_select,
    variational,
)
from planners.kernels.planner_model import rollout, tyre_table
from planners.kernels.population import evaluate_population
from planners.kernels.problem import ProblemKernelParams

VEHICLE = VehicleParams()
VP = VEHICLE.kernel()
TYRE = tyre_table(VP.b, VP.c, VP.e)
CONFIG = GAConfig()
CP = cost_params(CostWeights(), VEHICLE, (-1.75, 1.75), CONFIG.dt)
G = CONFIG.kernel()
N = CONFIG.n_steps
PAPER = G._replace(add_mut=0.0)  # the paper's purely multiplicative mutation


@pytest.fixture(scope="module")
def track(make_straight_table):
    """A 1 km straight road."""
    return make_straight_table(1000.0, 2001)


def problem_on(track):
    return ProblemKernelParams(track, VP, TYRE, CP, N, CONFIG.model_dt, CONFIG.n_sub)


def run_plan(track, x0, seed, obstacles=None, previous=None, g=G):
    obstacles = np.zeros((0, NO)) if obstacles is None else obstacles
    previous = np.zeros(NG) if previous is None else previous
    best = np.empty(NG)
    states = np.empty((N + 1, 8))
    inputs = np.empty((N, 2))
    history = np.empty(g.n_gen)
    cost, n_bad = plan(x0, 8.0, obstacles, previous, g, problem_on(track),
                       np.random.default_rng(seed), best, states, inputs, history,
                       np.empty((0, g.n_pop, N, 2)))
    return cost, n_bad, best, states, inputs, history


def test_candidate_inputs_are_linear_ramps_from_b():
    out = np.empty((20, 2))
    candidate_inputs(np.array([0.01, -0.2, 30.0, 100.0]), 20, out)
    i = np.arange(20)
    np.testing.assert_array_equal(out[:, 0], 0.01 * i - 0.2)
    np.testing.assert_array_equal(out[:, 1], 30.0 * i + 100.0)


def test_variational_candidates_scale_b_by_all_nine_combinations():
    out = np.empty((9, NG))
    variational(np.array([0.01, 0.4, 20.0, -1000.0]), 0.1, out)
    for i1, f1 in enumerate((0.9, 1.0, 1.1)):
        for i2, f2 in enumerate((0.9, 1.0, 1.1)):
            np.testing.assert_allclose(out[3 * i1 + i2], [0.01, 0.4 * f1, 20.0, -1000.0 * f2],
                                       rtol=1e-15)


def test_initial_population_structure():
    previous = np.array([0.002, 0.3, -10.0, 800.0])
    pop = np.empty((50, NG))
    initial_population(previous, G, N, np.random.default_rng(0), pop)
    np.testing.assert_array_equal(pop[0], previous)
    expected = np.empty((9, NG))
    variational(previous, G.var, expected)
    np.testing.assert_array_equal(pop[1:N_KEPT], expected)
    rand = pop[N_KEPT:]
    end1 = rand[:, 0] * 19 + rand[:, 1]
    end2 = rand[:, 2] * 19 + rand[:, 3]
    # eq:GA_prob3 as read: b = k lim, ramp ends at k' lim, k, k' uniform in [-1, 1]
    assert np.all(np.abs(rand[:, 1]) <= G.lim_u1) and np.all(np.abs(end1) <= G.lim_u1 + 1e-12)
    assert np.all(np.abs(rand[:, 3]) <= G.lim_u2) and np.all(np.abs(end2) <= G.lim_u2 + 1e-9)
    assert rand[:, 1].min() < -0.5 * G.lim_u1 and rand[:, 1].max() > 0.5 * G.lim_u1
    rng = np.random.default_rng(0)  # the draws, in order: k_b1, k_a1, k_b2, k_a2
    k = 2.0 * rng.random(4) - 1.0
    assert rand[0, 1] == k[0] * G.lim_u1
    assert rand[0, 0] == pytest.approx((k[1] * G.lim_u1 - rand[0, 1]) / 19, rel=1e-14)


def test_fitness_is_reciprocal_and_zero_for_non_finite():
    out = np.empty(4)
    fitness_of(np.array([2.0, np.inf, np.nan, 0.5]), out)
    np.testing.assert_array_equal(out, [0.5, 0.0, 0.0, 2.0])


def test_roulette_frequencies_are_proportional_to_fitness():
    fitness = np.array([1.0, 2.0, 3.0, 4.0, 0.0, 10.0])
    n = 40_000
    picks = np.empty(n, dtype=np.int64)
    roulette_select(fitness, np.random.default_rng(12345), picks)
    counts = np.bincount(picks, minlength=6)
    assert counts[4] == 0  # zero fitness, never selected
    expected = n * fitness / fitness.sum()
    keep = fitness > 0
    chi2 = np.sum((counts[keep] - expected[keep]) ** 2 / expected[keep])
    assert chi2 < 18.47  # chi-square, 4 degrees of freedom, p = 0.001


def test_roulette_is_uniform_when_no_fitness_is_positive():
    picks = np.empty(6000, dtype=np.int64)
    roulette_select(np.zeros(3), np.random.default_rng(1), picks)
    counts = np.bincount(picks, minlength=3)
    assert np.all(np.abs(counts - 2000) < 4 * math.sqrt(2000 * 2 / 3))


def test_crossover_is_eq_ga_prob7_with_one_alpha_per_gene():
    p1 = np.array([1.0, -2.0, 300.0, 4.0])
    p2 = np.array([-0.5, 6.0, -100.0, 40.0])
    c1 = np.empty(NG)
    c2 = np.empty(NG)
    crossover(p1, p2, np.random.default_rng(7), c1, c2)
    alpha = np.random.default_rng(7).random(NG)
    np.testing.assert_allclose(c1, alpha * p1 + (1 - alpha) * p2, rtol=1e-15)
    np.testing.assert_allclose(c2, (1 - alpha) * p1 + alpha * p2, rtol=1e-15)


def test_mutation_is_eq_ga_prob8():
    genes0 = np.array([0.02, -0.3, 50.0, 700.0])
    g = PAPER._replace(mut_threshold=0.5, mut_range=0.4)
    genes = genes0.copy()
    mutate(genes, g, N, np.random.default_rng(3))
    rng = np.random.default_rng(3)
    expected = genes0.copy()
    n_mutated = 0
    for k in range(NG):
        if rng.random() >= 0.5:  # beta_x >= beta_th
            expected[k] *= 1.0 + (2.0 * rng.random() - 1.0) * 0.4
            n_mutated += 1
    assert 0 < n_mutated < NG  # the seed exercises both branches
    np.testing.assert_array_equal(genes, expected)


def test_mutation_never_moves_zero_genes_unless_additive():
    genes = np.zeros(NG)
    mutate(genes, PAPER._replace(mut_threshold=0.0), N, np.random.default_rng(0))
    np.testing.assert_array_equal(genes, 0.0)
    mutate(genes, PAPER._replace(mut_threshold=0.0, add_mut=0.2), N, np.random.default_rng(0))
    assert np.all(genes != 0.0)
    assert abs(genes[1]) <= 0.2 * G.lim_u1 and abs(genes[0]) <= 0.2 * G.lim_u1 / 19


def test_next_generation_keeps_the_elite_and_its_variations():
    rng = np.random.default_rng(5)
    genes = rng.uniform(-1.0, 1.0, (50, NG))
    costs = rng.uniform(1.0, 2.0, 50)
    costs[17] = 0.5
    costs[3] = np.nan
    out = np.empty_like(genes)
    g = G._replace(mut_threshold=1.0)  # beta < 1 always: no mutation
    next_generation(genes, costs, g, N, np.random.default_rng(0), out)
    np.testing.assert_array_equal(out[0], genes[17])
    expected = np.empty((9, NG))
    variational(genes[17], g.var, expected)
    np.testing.assert_array_equal(out[1:N_KEPT], expected)
    # continuous crossover: children lie in the hull of the parents, gene by gene
    assert np.all(out[N_KEPT:] >= genes.min(axis=0)) and np.all(out[N_KEPT:] <= genes.max(axis=0))
    out_mut = np.empty_like(genes)
    next_generation(genes, costs, G._replace(mut_threshold=0.0), N, np.random.default_rng(0),
                    out_mut)
    np.testing.assert_array_equal(out_mut[0], genes[17])  # the elite is spared
    assert np.all(out_mut[1:] != out[1:])


def toy_cost(genes, target):
    w = np.array([400.0, 4.0, 1e-5, 1e-7])
    return 1.0 + ((genes - target) ** 2 * w).sum(axis=1)


def test_ga_operators_find_the_optimum_of_a_quadratic_toy_problem():
    target = np.array([0.02, 0.3, -60.0, 1500.0])  # inside the eq:GA_prob3 search space
    g = G._replace(add_mut=0.05)
    genes = np.empty((50, NG))
    scratch = np.empty_like(genes)
    rng = np.random.default_rng(2024)
    initial_population(np.zeros(NG), g, N, rng, genes)
    history = []
    for _ in range(60):
        costs = toy_cost(genes, target)
        history.append(costs.min())
        next_generation(genes, costs, g, N, rng, scratch)
        genes, scratch = scratch, genes
    best = genes[np.argmin(toy_cost(genes, target))]
    assert np.all(np.diff(history) <= 0.0)  # elitism
    assert history[-1] < 1.0 + 2e-3 < history[0]
    np.testing.assert_allclose(best, target, atol=0, rtol=0.1)


def test_fused_evaluation_equals_trajectory_cost_of_the_rollout(track):
    x0 = np.array([10.0, 0.5, 0.05, 7.0, 0.1, 0.05, 0.02, 100.0])
    genes = np.array([[0.01, 0.2, 100.0, -500.0], [0.0, 1.5, 0.0, 8000.0]])  # second exceeds
    inputs = np.empty((2, 20, 2))
    population_inputs(genes, 20, inputs)
    obstacles = np.array([[30.0, -1.3, 0.0, 2.0, 0.0, 2.0, 1.0]])
    predictions = np.empty((21, 1, NO))
    predict_obstacles(obstacles, 20, 0.12, track.length, predictions)
    costs = np.empty(2)
    evaluate_population(x0, inputs, 0, 8.0, predictions, 0.06, 2, track, VP, TYRE, CP, costs)
    for j in range(2):
        clipped = np.clip(inputs[j], [-1.0, -5000.0], [1.0, 5000.0])
        states = np.empty((21, 8))
        rollout(x0, clipped, 0.06, 2, track, VP, TYRE, states)
        assert costs[j] == pytest.approx(
            trajectory_cost(states, inputs[j], 8.0, predictions, track, CP), rel=1e-12)


def test_plan_is_deterministic_for_seed_and_varies_with_it(track):
    x0 = np.array([5.0, 0.8, 0.25, 7.0, 0.0, 0.0, 0.0, 0.0])  # heading for the left edge
    a = run_plan(track, x0, 11)
    b = run_plan(track, x0, 11)
    c = run_plan(track, x0, 12)
    np.testing.assert_array_equal(a[2], b[2])
    np.testing.assert_array_equal(a[3], b[3])
    assert a[0] == b[0]
    assert not np.array_equal(a[2], c[2])


def test_plan_is_identical_for_any_thread_count(track):
    x0 = np.array([5.0, -0.6, 0.02, 9.0, 0.0, 0.0, 0.0, 50.0])
    n = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = run_plan(track, x0, 3)
    finally:
        numba.set_num_threads(n)
    many = run_plan(track, x0, 3)
    np.testing.assert_array_equal(one[2], many[2])
    np.testing.assert_array_equal(one[5], many[5])


def test_best_cost_never_increases_across_generations(track):
    x0 = np.array([5.0, 1.2, 0.1, 6.0, 0.0, 0.0, 0.1, 0.0])
    cost, n_bad, best, states, inputs, history = run_plan(track, x0, 0, g=G._replace(n_gen=15))
    assert np.all(np.diff(history) <= 0.0)
    assert history[-1] == cost
    assert n_bad == 0


def test_plan_beats_doing_nothing_and_returns_its_prediction(track):
    x0 = np.array([5.0, 1.0, 0.25, 7.0, 0.0, 0.0, 0.0, 0.0])  # heading for the left edge
    cost, _, best, states, inputs, history = run_plan(track, x0, 0)
    zero = np.zeros((1, 20, 2))
    idle = np.empty(1)
    evaluate_population(x0, zero, 0, 8.0, np.empty((21, 0, NO)), 0.06, 2, track, VP, TYRE, CP,
                        idle)
    assert cost < 0.5 * idle[0]
    assert inputs[0, 0] == pytest.approx(best[1])  # the applied input is b
    assert inputs[0, 0] < 0.0  # steers right, back towards the centre
    states_ref = np.empty((21, 8))
    rollout(x0, inputs, 0.06, 2, track, VP, TYRE, states_ref)
    np.testing.assert_array_equal(states, states_ref)
    assert np.all(np.abs(inputs[:, 0]) <= 1.0) and np.all(np.abs(inputs[:, 1]) <= 5000.0)


def test_plan_stays_finite_for_a_non_finite_state(track):
    x0 = np.full(8, np.nan)
    previous = np.array([0.0, 0.1, 0.0, 10.0])
    cost, n_bad, best, states, inputs, history = run_plan(track, x0, 0, previous=previous)
    assert cost == math.inf
    assert n_bad == G.n_pop + (G.n_gen - 1) * (G.n_pop - 1)
    assert np.all(np.isfinite(best)) and np.all(np.isfinite(inputs))


def test_recorded_generations_replay_to_the_plan_history(track):
    x0 = np.array([5.0, 0.4, 0.05, 8.0, 0.0, 0.0, 0.0, 50.0])
    recorded = np.empty((G.n_gen, G.n_pop, N, 2))
    history = np.empty(G.n_gen)
    plan(x0, 8.0, np.zeros((0, NO)), np.zeros(NG), G, problem_on(track),
         np.random.default_rng(5), np.empty(NG), np.empty((N + 1, 8)),
         np.empty((N, 2)), history, recorded)
    costs = np.empty(G.n_pop)
    for gen in range(G.n_gen):
        evaluate_population(x0, recorded[gen], 0, 8.0, np.empty((21, 0, NO)), 0.06, 2, track,
                            VP, TYRE, CP, costs)
        assert costs.min() == history[gen]
