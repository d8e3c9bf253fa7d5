"""The paper's experiments: architectures, shaping schedules, the runner and its reports."""
