"""Switching controller, signal processing, recorder, evaluation and the ``bento`` command."""
