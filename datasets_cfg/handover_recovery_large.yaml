# About twice the train demonstrations of `handover_recovery` (38 per role and strategy), pushed off
# course 2.5 times as often: what the shipped handover clone was trained on (docs/handover_training.md,
# "Closed loop, per row"). Same seed, roles and held-out split as `handover`, so replay evaluations see
# the same held-out demos.
name: handover_recovery_large
repo_id: cogail/handover_recovery_large
source: handover_scripted
fps: 20
seed: 0
max_steps: 300
roles: [0, 1]
episodes:
  train: [38, 38, 38, 38]
  heldout: [9, 8, 8, 8]
# Each step, each arm not already pushed starts a push with probability `rate` (see handover_recovery).
perturbation:
  train: {rate: 0.05, scale: 0.5, steps: 4}
