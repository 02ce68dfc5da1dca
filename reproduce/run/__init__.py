"""One DDPG run: train it into a run directory, evaluate its actor, verify it, and the
run directory's schema and manifest."""
