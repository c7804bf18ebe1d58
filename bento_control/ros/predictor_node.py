"""The ``switch_predictor`` node (autonomous switching; entry point ``bento-predictor``).

See :mod:`bento_control.ros.learning_nodes` for its topics and lockstep.
"""
from __future__ import annotations

from bento_control.ros.common import main_for
from bento_control.ros.learning_nodes import LearnerNode


class SwitchPredictorNode(LearnerNode):
    ROLE = "predictor"


main = main_for(SwitchPredictorNode)

if __name__ == "__main__":
    main()
