# Learning and feedback nodes with the paper's parameters (sections II.C-II.E).
# Units: s, rad/s (gripper m/s). `bento bench` / `bento demo` use the same values.
switching_learner:            # adaptive switching: 5 GVFs, TD(lambda), shared trace
  ros__parameters:
    lockstep: true
    alpha: 0.0025
    lambda: 0.99
    gamma: 0.9
    move_threshold: [0.05, 0.05, 0.05, 0.05, 0.01]   # |velocity| above which a joint "moves"
    tiles: 6
    tilings: 4
    memory: 1048576           # 2^20 hashed features
    tile_seed: 0
    trace_threshold: 1.0e-6
    checkpoint_dir: ""        # set by the launcher: checkpoints every checkpoint_period s
    checkpoint_period: 5.0
    resume: false             # true: start from the last checkpoint if it matches
switch_predictor:             # autonomous switching: 5 GVFs, GTD(lambda)
  ros__parameters:
    lockstep: true
    alpha: 0.025
    beta: 0.000025
    lambda: 1.0
    threshold: 0.3
    threshold_mode: fixed     # fixed | confidence (threshold * (1 + ude_gain * UDE))
    ude_gain: 1.0
    ude_beta: 0.01            # rate of the EMAs behind UDE, per step
    move_threshold: [0.05, 0.05, 0.05, 0.05, 0.01]
    tiles: 6
    tilings: 4
    memory: 1048576
    tile_seed: 1
    trace_threshold: 1.0e-6
    checkpoint_dir: ""
    checkpoint_period: 5.0
    resume: false
haptic_feedback:
  ros__parameters:
    lockstep: true
    enabled: true             # false: the paper's without-feedback condition
    gain: 1.0                 # vibration = min(1, gain * prediction) ...
    floor: 0.05               # ... for predictions of at least this, else 0
    led_hold: 0.5             # s the LED stays on after an automatic switch
    uninformative: false      # ablation: vibrate with noise of the same mean (seeded with the session's seed)
    serial_port: ""           # e.g. /dev/ttyUSB0: one line "V<0-255> L<0|1>" per step
    baudrate: 115200
