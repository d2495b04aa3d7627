# A tiny scripted Fetch-Quest dataset for tests and smoke runs: one demonstration per strategy and split.
name: fetch_quest_tiny
repo_id: cogail/fetch_quest_tiny
source: scripted
fps: 10
seed: 0
max_steps: 300
episodes:
  train: [1, 1, 1, 1]
  heldout: [1, 1, 1, 1]
