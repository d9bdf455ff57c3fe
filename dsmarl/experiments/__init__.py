"""Recipes (reproduce/*.yaml) expanded into runs, executors (local pool, Ray), report and plots."""
