"""The N-step-ahead planner: the expected-entropy rewards and their projected-gradient optimum."""
