"""Exceptions of the bag tools."""


class BagError(Exception):
    """A bag cannot be written, read or understood; the message names the path."""
