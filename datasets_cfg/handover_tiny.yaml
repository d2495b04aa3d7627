# A tiny scripted handover dataset for tests and smoke runs: one demonstration per role and split.
name: handover_tiny
repo_id: cogail/handover_tiny
source: handover_scripted
fps: 20
seed: 0
max_steps: 300
roles: [0, 1]
episodes:
  train: [1, 0, 0, 0]
  heldout: [0, 0, 0, 1]
