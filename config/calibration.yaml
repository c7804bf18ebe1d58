# Written by `bento experiment calibrate` (not yet run: the fit's starting values).
input:
  ros__parameters:
    user:
      press_lead: 0.3
      press_interval: 0.35
      verify_median: 0.45
      spread: 0.25
      extra_press_p: 0.05
      speed_scale: 1.0
