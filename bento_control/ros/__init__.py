"""The ROS adapters: one module per node (arm, input, controller, learner, predictor, haptic) and
their glue."""
