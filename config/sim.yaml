# Simulated arm (bento-arm-sim). Units: s, rad/s.
arm_sim:
  ros__parameters:
    lockstep: true              # simulated time: publish /clock, step when the step's command came
    dt: 0.05                    # control step (20 Hz)
    substeps: 12                # physics steps per control step (240 Hz)
    seed: 0
    watchdog_timeout: 0.25      # real time: stop all joints after this long without a command
    lockstep_timeout: 30.0      # lockstep: fail loudly after this long (wall) without the step's command
    expected_subscribers: 1     # lockstep starts when joint_states has this many subscribers
    diagnostics_period: 1.0
