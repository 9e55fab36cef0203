"""Benchmarks of the environments, MBAE and the updates; not installed. From the repository root:
``python -m benchmarks.<name> --help``. Each prints its numbers and writes them to a JSON file."""
