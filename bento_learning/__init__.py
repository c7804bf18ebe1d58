"""The learning core: hashed tile coding, TD(lambda), GTD(lambda), checkpoints (no ROS)."""
from .gtd import GTDLambda
from .td import TDLambda
from .tiles import TileCoder

__all__ = ["GTDLambda", "TDLambda", "TileCoder"]
