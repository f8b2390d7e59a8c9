"""Tiny FMUs with known answers (source, gain, integrator) for testing masters."""
