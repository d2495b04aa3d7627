# The default handover dataset's episodes (same splits, counts and seeds as `handover`), with train
# demonstrations that teach recovery (DART-style): now and then a hand is pushed off its course for a few
# steps, and the dataset records the demonstrator's own action for the state the push led to, so a clone
# learns how to come back from where its errors take it. The held-out split is played unperturbed, as the
# demonstrations a policy is evaluated against are.
name: handover_recovery
repo_id: cogail/handover_recovery
source: handover_scripted
fps: 20
seed: 0
max_steps: 300
roles: [0, 1]
episodes:
  train: [19, 19, 19, 18]
  heldout: [9, 8, 8, 8]
# Per split: each step, each arm not already pushed starts a push with probability `rate`; a push adds a
# fixed translation command of length `scale` (action units of 0.05 m per step) in a random direction for
# `steps` steps. Rotation and gripper commands are never pushed. A demonstration that then fails is
# dropped and replaced by the split's next seed, as any failed one is.
perturbation:
  train: {rate: 0.02, scale: 0.5, steps: 4}
