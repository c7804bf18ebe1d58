"""The ``switching_learner`` node (adaptive switching; entry point ``bento-learner``).

See :mod:`bento_control.ros.learning_nodes` for its topics and lockstep.
"""
from __future__ import annotations

from bento_control.ros.common import main_for
from bento_control.ros.learning_nodes import LearnerNode


class SwitchingLearnerNode(LearnerNode):
    ROLE = "learner"


main = main_for(SwitchingLearnerNode)

if __name__ == "__main__":
    main()
