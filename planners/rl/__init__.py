"""The learned controller: a trained stable-baselines3 policy and its model file.

Training lives in :mod:`planners.training`; nothing here imports it.
"""
