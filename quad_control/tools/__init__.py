"""Command-line tools behind ``quad`` (experiment runner, benchmarks, ...)."""
