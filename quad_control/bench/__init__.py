"""Benchmark scripts: they print figures and ratios against a baseline measured in the same run;
nothing here asserts a time."""
