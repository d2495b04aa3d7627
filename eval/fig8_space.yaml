# The strategy space along the lambda_3 sweep of Fig. 8: the paper (§IV-B) reads a negative lambda_3 as
# making the strategy space less separable. Same runs as fig8 (same variants, budgets and settings), so
# running either first trains them for both.
name: fig8_space
kind: strategy_space
title: "Fig. 8 runs: strategy space of alpha-1 for classifier weights lambda_3"
caption: >
  Each point is psi(history, human action) of one held-out frame, from the last checkpoint of each
  variant's first seed. Separability (mean over seeds): silhouette of the codes by label, k-NN
  accuracy cross-validated over held-out episodes, NMI of k-means clusters against the labels.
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
