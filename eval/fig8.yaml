# Fig. 8 of the paper (§IV-B): the classifier weight lambda_3 swept on alpha-1. The paper reports that a
# negative lambda_3 makes the strategy space less separable and that success improves as |lambda_3|
# shrinks (its caption lists 0.3, 0.1, 0.01, 0); both signs are swept so either reading can be checked.
name: fig8
kind: curves
title: "Fig. 8: replay success of alpha-1 for classifier weights lambda_3"
caption: >
  Same axes as Fig. 7; one line per lambda_3 (`policy.lambda_classifier`), 0 being Co-GAIL's
  objective on alpha-1's network. Lines are the mean over seeds, bands the 95% t-interval.
metric: replay_success
reference: scripted_replay
env: fetch_quest
variants:
  - {label: "lambda_3 = 0.3", policy: cogail_alpha1, train: {policy.lambda_classifier: 0.3}}
  - {label: "lambda_3 = 0.1", policy: cogail_alpha1, train: {policy.lambda_classifier: 0.1}}
  - {label: "lambda_3 = 0.01", policy: cogail_alpha1, train: {policy.lambda_classifier: 0.01}}
  - {label: "lambda_3 = 0", policy: cogail_alpha1, train: {policy.lambda_classifier: 0.0}}
  - {label: "lambda_3 = -0.01", policy: cogail_alpha1, train: {policy.lambda_classifier: -0.01}}
  - {label: "lambda_3 = -0.1", policy: cogail_alpha1, train: {policy.lambda_classifier: -0.1}}
  - {label: "lambda_3 = -0.3", policy: cogail_alpha1, train: {policy.lambda_classifier: -0.3}}
budgets:
  tiny: {budget: tiny, dataset: fetch_quest_tiny, seeds: 2}
  small: {budget: small, dataset: fetch_quest, seeds: 2}
  medium: {budget: paper, dataset: fetch_quest, seeds: 2, train: {total_env_steps: 600000, env_eval_freq: 25}}
  paper: {budget: paper, dataset: fetch_quest, seeds: 5, train: {total_env_steps: 3000000, env_eval_freq: 30}}
