# Learning parameters of the paper (sections II.C-II.D), as ROS parameter files are laid out
# (node_name: ros__parameters: ...). The learner nodes that read these arrive with later
# issues; the values here are the paper's and are used by `bento bench` / `bento demo`.
switching_learner:            # adaptive switching: 5 GVFs, TD(lambda)
  ros__parameters:
    alpha: 0.0025
    lambda: 0.99
    gamma: 0.9
    tiles: 6
    tilings: 4
    memory: 1048576           # 2^20 hashed features
    trace_threshold: 1.0e-6
switch_predictor:             # autonomous switching: 5 GVFs, GTD(lambda)
  ros__parameters:
    alpha: 0.025
    beta: 0.000025
    lambda: 1.0
    threshold: 0.3
    tiles: 6
    tilings: 4
    memory: 1048576
    trace_threshold: 1.0e-6
