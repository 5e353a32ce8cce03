"""Benchmark task families, prompts, scene samplers, goal checks, the oracle and the runner."""
