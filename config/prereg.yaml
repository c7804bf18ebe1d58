# Pre-registration of the simulated user's trust and perception (bento_sim/user.py), issue 16.
#
# These are the parameters that no condition without autonomous switching can inform (a
# static or adaptive list never switches for the user, never vibrates). They are set here
# from the stated sources, committed together with the calibrated timing
# (calibration.yaml) and the hypotheses below, BEFORE any autonomous-condition result was
# measured; they are never chosen by looking at autonomous-condition outcomes. Every
# experiment's manifest.json records this file's SHA-256 (prereg_sha256).
#
# Hypotheses (Experiment 2, --input emg_synthetic, 180 s trials; each over >= 20 paired
# seeds, paired differences "without feedback - with feedback" with 95 % t intervals):
#   H1  fewer automatic switches without feedback than with;
#   H2  more manual switches per sequence without feedback;
#   H3  more errors (sequences with an overshoot or a correction) per sequence without feedback;
#   H4  longer sequences (s per sequence) without feedback;
#   H5  after 180 s with feedback, automatic switching persists through a following 180 s
#       without it (one trial, learners and user carried over): more automatic switches in
#       those 180 s than in the first 180 s of a session that never had feedback.
# A hypothesis holds when its paired difference's 95 % interval excludes 0 in its direction.
# Ablations that should remove or weaken the effect (each reported): a user that cannot learn
# trust (trust_rate 0, vibration_rate 0); a user that never presses before the arm could have
# switched (hold_after_stop 0.15 s: three steps, after the arm's decision and the switch); a
# device that vibrates without information (haptic uninformative: noise of the same mean).
# Robustness: every parameter below and every calibrated one, one at a time, x0.5 and x2,
# with the share of those runs in which each hypothesis's sign holds.
input:
  ros__parameters:
    user:
      # Stop-signal reaction time: a prepared response can be withdrawn only if the signal
      # to stop comes >= ~200 ms before it (Logan & Cowan 1984; Verbruggen et al. 2019,
      # eLife 8:e46323, typical SSRT 200-250 ms). The cue of an automatic switch is that signal.
      commit_time: 0.2          # s
      # The briefing said the arm may switch for the user; before any experience a switch
      # is taken as unlikely in any one situation (judgement: below wait_criterion, so a new
      # user presses as it would with a static list). No literature value.
      trust_prior: 0.2
      # Trust in automation follows recent experience over a few events (Lee & Moray 1992,
      # Ergonomics 35:1243; Yang et al. 2017, HRI: trust dynamics): exponential recency
      # weight 0.3 (about three events of memory). Judgement within that range.
      trust_rate: 0.3
      # Wait for the arm when a switch is more likely than not: a wait for nothing and a
      # press past an automatic switch cost about the same (one extra press interval).
      wait_criterion: 0.5
      # Patience: the longest the user holds a press for the arm, measured from the stop.
      # About three reaction times (judgement; the value the earlier user used with feedback).
      wait_max: 1.5             # s
      # The briefing that vibration announces a switch: a clearly felt level of 0.5 adds
      # 2 log-odds (from the prior 0.2 to P 0.65: the user waits). Judgement.
      vibration_prior: 4.0      # log-odds per unit of felt level
      # Learning the vibration's meaning: one logistic-regression step per observed outcome
      # with something felt (learning rate; judgement, the same order as trust_rate x logit range).
      vibration_rate: 2.0
      # Detection threshold of the vibration, in the device's 0..1 command: small coin
      # motors on the forearm are barely felt below ~10 % drive (judgement; vibrotactile
      # detection is ~0.1-1 um at 250 Hz, Verrillo 1963, and the paper's device is not specified).
      vibration_detect: 0.1
      # Intensity noise: Weber fraction of vibrotactile amplitude ~0.2 (Craig 1972,
      # Percept. Psychophys. 11:150; Gescheider et al. 1990: difference limens 1-2 dB).
      vibration_weber: 0.2
      # Extra checking of an automatic switch the user did not expect: up to one more
      # reaction time (the paper's Discussion: "less time verifying the choices of the
      # system" with practice); it shrinks as (1 - belief). Judgement.
      verify_surprise: 0.45     # s
