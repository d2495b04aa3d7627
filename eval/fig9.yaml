# Fig. 9 of the paper (§IV-C): the role detector (alpha-2) trained on the Fetch-Quest demonstrations' train
# split: its training curve, and how many steps of the human's actions it needs to tell the role on the
# held-out demonstrations. Each run is `cogail role-detector train`; `budget` only names the runs' folder,
# the detector's length is its `epochs` (the paper's 100).
name: fig9
kind: detector_curves
title: "Fig. 9: role detector training and held-out accuracy against steps read"
caption: >
  Left: accuracy after the whole sequence per epoch (train dashed, held-out solid). Right: held-out
  accuracy after reading the first L steps of the human's actions. Lines are the mean over detector
  seeds, bands the 95% t-interval.
env: fetch_quest
variants:
  - {label: GRU detector (human actions), policy: cogail_role_detector}
budgets:
  tiny: {budget: tiny, dataset: fetch_quest_tiny, seeds: 2, train: {epochs: 3, detector.device: cpu}}
  small: {budget: small, dataset: fetch_quest, seeds: 3, train: {epochs: 30}}
  medium: {budget: paper, dataset: fetch_quest, seeds: 5, train: {epochs: 100}}
  paper: {budget: paper, dataset: fetch_quest, seeds: 5, train: {epochs: 100}}
