"""The bag nodes: the recorder and the player."""
