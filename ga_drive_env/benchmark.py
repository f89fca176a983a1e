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
