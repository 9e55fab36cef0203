"""Builders that turn a Hydra config into a training run. The only place that reads configs."""
