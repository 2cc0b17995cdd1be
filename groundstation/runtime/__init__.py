"""The flight runtime: estimator, safety supervisor, mission, the 15 Hz loop and its records."""
