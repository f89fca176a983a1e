"""Reinforcement learning with stable-baselines3: the policy wrapper, training, progress."""
