"""TensorDict modules: actors, value networks, world models and the MBAE exploration module."""
