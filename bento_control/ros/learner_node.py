"""The ``switching_learner`` node (adaptive switching; entry point ``bento-learner``): the
``learner`` row of :mod:`bento_control.graph.nodes` run by
:class:`~bento_control.ros.learning_nodes.LearnerNode` (its topics and lockstep).
"""
from __future__ import annotations

import functools

from bento_control.ros.common import main_for
from bento_control.ros.learning_nodes import LearnerNode

main = main_for(functools.partial(LearnerNode, "learner"))

if __name__ == "__main__":
    main()
