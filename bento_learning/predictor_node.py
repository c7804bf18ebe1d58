"""Entry module of the predictor node (`python -m bento_learning.predictor_node`); see :mod:`bento_learning.nodes`."""
from .nodes import predictor_main as main

if __name__ == "__main__":
    main()
