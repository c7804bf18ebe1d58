"""The learning core: hashed tile coding, TD(lambda), GTD(lambda), checkpoints (no ROS)."""
from bento_learning.gtd import GTDLambda
from bento_learning.td import TDLambda
from bento_learning.tiles import TileCoder

__all__ = ["GTDLambda", "TDLambda", "TileCoder"]
