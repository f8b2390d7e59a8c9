"""Fault injection: what a host or a user can do wrong, and what the software makes of it."""
