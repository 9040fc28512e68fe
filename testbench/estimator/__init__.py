"""estimator blocks."""
