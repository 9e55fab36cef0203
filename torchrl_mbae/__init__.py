"""Model-Based Action Exploration for TorchRL."""
