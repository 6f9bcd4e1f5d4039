"""The simulated robot and the paper's simulation study (issue 3): plant, sensors, baselines, scenarios."""
