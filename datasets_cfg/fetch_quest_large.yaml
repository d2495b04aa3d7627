# fetch_quest with four times the train demos of its rarest strategies (80 per strategy label) and the very
# same held-out split (same seed, same held-out counts: its 60 held-out episodes are fetch_quest's, frame
# for frame). For the role detector, whose misses on fetch_quest are the strategy-0 demos it has only 20 of.
# Strategy s: the human fetches diamond D(s // 2), the robot the other; s % 2 says who fetches first
# (0 = the human), which is also the role label.
name: fetch_quest_large
repo_id: cogail/fetch_quest_large
source: scripted
fps: 10
seed: 0
max_steps: 300
episodes:
  train: [80, 80, 80, 80]
  heldout: [20, 20, 10, 10]
