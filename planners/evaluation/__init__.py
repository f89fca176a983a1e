"""Evaluation: the episode loop, sweeps, metrics, figures, reports, results document, timing."""
