"""Entry module of the learner node (`python -m bento_learning.learner_node`); see :mod:`bento_learning.nodes`."""
from .nodes import learner_main as main

if __name__ == "__main__":
    main()
