# Switching controller (bento-controller). Units: rad/s (gripper m/s), s.
switching_controller:
  ros__parameters:
    method: static              # static | adaptive | autonomous
    lockstep: true
    dt: 0.05
    max_velocity: [4.7, 4.7, 6.6, 5.8, 0.29]     # proportional 1.0 drives a joint this fast
    move_threshold: [0.05, 0.05, 0.05, 0.05, 0.01]  # measured speed above which a joint "moved"
    command_timeout: 0.25       # real time: no user command this long -> velocity 0
    lockstep_timeout: 30.0      # lockstep: fail loudly when a step's inputs never complete
