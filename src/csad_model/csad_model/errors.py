"""Errors of csad_model (one module, as rosbags does)."""


class ModelError(ValueError):
    """A parameter set that cannot be used: unknown, incomplete, or physically invalid."""
