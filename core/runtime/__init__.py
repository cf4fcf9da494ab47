"""Sessions as they run: stepping, executors (here, a local pool, Ray), experiments, policies, the gym env."""
