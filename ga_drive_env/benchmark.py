"""Env step throughput, measured the same way for any Gymnasium env."""

from __future__ import annotations

import time
from collections.abc import Callable

import gymnasium as gym


def time_steps(make_env: Callable[[], gym.Env], n_steps: int = 20_000, seed: int = 0,
               warmup: int = 200) -> float:
    """Steps per second of ``make_env()`` under uniformly random actions, resets included.

    The first ``warmup`` steps (JIT compilation, caches) are not timed; the action samples
    are drawn before timing so only ``step``/``reset`` are measured.
    """
    env = make_env()
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(1000)]
    env.reset(seed=seed)
    for i in range(warmup):
        _, _, term, trunc, _ = env.step(actions[i % len(actions)])
        if term or trunc:
            env.reset()
    start = time.perf_counter()
    for i in range(n_steps):
        _, _, term, trunc, _ = env.step(actions[i % len(actions)])
        if term or trunc:
            env.reset()
    elapsed = time.perf_counter() - start
    env.close()
    return n_steps / elapsed


def time_vector_steps(make_vec: Callable[[], gym.vector.VectorEnv], n_steps: int = 200,
                      seed: int = 0, warmup: int = 20) -> float:
    """Car steps per second (batch steps times cars) of ``make_vec()`` under random actions.

    Autoresets happen inside the timed steps, as in training.
    """
    env = make_vec()
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(50)]
    env.reset(seed=seed)
    for i in range(warmup):
        env.step(actions[i % len(actions)])
    start = time.perf_counter()
    for i in range(n_steps):
        env.step(actions[i % len(actions)])
    elapsed = time.perf_counter() - start
    env.close()
    return n_steps * env.num_envs / elapsed
