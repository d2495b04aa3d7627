# The default robosuite handover dataset: scripted demonstrations sized like Co-GAIL's handover data
# (about 150 train and 66 held-out episodes), half of them in each role.
# Strategy s = where the giver offers the hammer, seen from the giver: 0 low_left, 1 low_right,
# 2 high_left, 3 high_right. Role 0: the human (arm 0) gives and the robot receives; role 1: the reverse.
# `cogail dataset build handover` plays the demonstrations in a process pool, one worker per core.
name: handover
repo_id: cogail/handover
source: handover_scripted
fps: 20
# Base of the demonstration seeds; every split draws from its own block, so held-out seeds never
# repeat a train seed. A failed demonstration is dropped and replaced by the split's next seed.
seed: 0
max_steps: 300
roles: [0, 1]
# Episodes per strategy label [0, 1, 2, 3] in each split, played once in each role: 150 train, 66 held out.
episodes:
  train: [19, 19, 19, 18]
  heldout: [9, 8, 8, 8]
