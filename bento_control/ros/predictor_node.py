"""The ``switch_predictor`` node (autonomous switching; entry point ``bento-predictor``): the
``predictor`` row of :mod:`bento_control.graph.nodes` run by
:class:`~bento_control.ros.learning_nodes.LearnerNode` (its topics and lockstep).
"""
from __future__ import annotations

import functools

from bento_control.ros.common import main_for
from bento_control.ros.learning_nodes import LearnerNode

main = main_for(functools.partial(LearnerNode, "predictor"))

if __name__ == "__main__":
    main()
