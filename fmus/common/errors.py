"""Errors the models raise for inputs or states outside their validity.

The FMU base turns `ModelInputError` into fmi2Discard and `ModelValidityError` into
fmi2Error, logging the message, so every message must be readable by a person: name the
quantity, give its value and say what was expected.
"""

from __future__ import annotations


class ModelInputError(ValueError):
    """An input is not finite or lies outside its declared range."""


class ModelValidityError(RuntimeError):
    """The model state left the range where its equations hold (e.g. the cavity collapsed
    onto the body, or the integration blew up)."""
