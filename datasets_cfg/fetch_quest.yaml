# The default 2D-Fetch-Quest dataset: scripted demonstrations in the proportions of Co-GAIL's own data
# (120 train demos in groups of 20-20-40-40, 60 held-out in groups of 20-20-10-10).
# Strategy s: the human fetches diamond D(s // 2), the robot the other; s % 2 says who fetches first
# (0 = the human), which is also the role label.
name: fetch_quest
repo_id: cogail/fetch_quest
source: scripted
fps: 10
# Base of the demonstration seeds; every split draws from its own block, so held-out seeds never
# repeat a train seed. A failed demonstration is dropped and replaced by the split's next seed.
seed: 0
max_steps: 300
# Episodes per strategy label [0, 1, 2, 3] in each split.
episodes:
  train: [20, 20, 40, 40]
  heldout: [20, 20, 10, 10]
