# The paper's Experiment 1 (Sec. II.E, Figs 2-3): an experienced operator with the gamepad
# does the two-phase unlearning task once, with adaptive and autonomous switching on; the
# trial ends when phase 2 is done (the simulated user reports it; with a person the
# experimenter presses d), at the latest after 15 min.
#   bento study run config/studies/experiment1.yaml --subject S01
study: experiment1
title: "Experiment 1: learning and unlearning to switch autonomously (gamepad)"
task: experiment1
input: gamepad
methods: [autonomous]
blocks: 1
order: fixed
seed: 1
duration_s: 900
stop: task
rest_s: 0
learners: fresh
instructions:
  before_study: >-
    Phase 1: with the shoulder far left, open and close the gripper; rotate the shoulder
    far right; open and close the gripper; rotate back. Repeat until the arm switches for
    you every time. Phase 2 (the experimenter tells you): open and close the gripper on
    the left side only, five times.
  autonomous: Adaptive and autonomous switching are on. Begin phase 1 when the trial starts.
