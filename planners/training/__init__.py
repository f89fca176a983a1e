"""Training the learned controller (stable-baselines3): runs, several runs and their summary.

Only the train command imports this package; running a trained policy needs
:mod:`planners.rl` alone (the policy wrapper and the model file).
"""
