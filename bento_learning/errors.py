"""Exceptions raised by the learning core."""


class LearningError(Exception):
    """Base class of errors raised by :mod:`bento_learning`."""


class CheckpointError(LearningError):
    """A checkpoint could not be written or read, or does not fit the caller's features."""
