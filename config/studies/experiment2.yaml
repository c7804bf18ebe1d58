# The paper's Experiment 2 (Sec. II.E, Figs 4-5): one subject with EMG does the four control
# methods for 3 min each, in 4 blocks; in every block the same sequence, starting at a method
# drawn at random ("semi-random", seeded per subject). Learners start fresh in every trial.
#   bento study run config/studies/experiment2.yaml --subject S01
# Rehearsal with the simulated user, no keys, 20 s trials:
#   bento study run config/studies/experiment2.yaml --subject S01 --input sim_user --auto --trial-seconds 20
study: experiment2
title: "Experiment 2: static, adaptive and autonomous switching, with and without feedback (EMG)"
task: experiment2
input: emg_lsl
methods: [static, adaptive, autonomous, autonomous-feedback]
blocks: 4
order: semi_random
seed: 2
duration_s: 180
stop: duration
rest_s: 60
learners: fresh
practice_s: 300
instructions:
  before_study: >-
    Five minutes of practice with the arm first. The task: start with the shoulder at the
    limit of its range, open the gripper, move the shoulder to the other side, close the
    gripper; repeat until the trial ends (3 min).
  static: >-
    Static list: the joints come in the same order every time you switch
    (shoulder, elbow, wrist rotation, wrist flexion, gripper).
  adaptive: >-
    Adaptive list: the arm puts the joint it expects you to use next first in the list.
  autonomous: >-
    Adaptive list with autonomous switching: the arm may switch for you (the LED lights);
    switch again if it chose the wrong joint.
  autonomous-feedback: >-
    Autonomous switching with feedback: the vibration on your forearm grows as the arm
    gets ready to switch for you (the LED lights when it does).
  rest: Rest your arm. The next trial starts when the experimenter starts it.
