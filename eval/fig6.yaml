# Fig. 6 of the paper (§IV-B; Fig. 2 is the same view of other methods): the strategy space, psi's code of
# every held-out demonstration frame coloured by strategy label, for alpha-1 and Co-GAIL. Same runs as
# fig7 (same budgets and settings), so running either first trains them for both.
name: fig6
kind: strategy_space
title: "Fig. 6: strategy space of alpha-1 and Co-GAIL"
caption: >
  Each point is psi(history, human action) of one held-out frame, from the last checkpoint of each
  variant's first seed. Separability (mean over seeds): silhouette of the codes by label, k-NN
  accuracy cross-validated over held-out episodes, NMI of k-means clusters against the labels.
env: fetch_quest
variants:
  - {label: alpha-1, policy: cogail_alpha1}
  - {label: Co-GAIL, policy: cogail}
budgets:
  tiny: {budget: tiny, dataset: fetch_quest_tiny, seeds: 2}
  small: {budget: small, dataset: fetch_quest, seeds: 3}
  medium: {budget: paper, dataset: fetch_quest, seeds: 2, train: {total_env_steps: 1500000, env_eval_freq: 25}}
  paper: {budget: paper, dataset: fetch_quest, seeds: 5, train: {total_env_steps: 3000000, env_eval_freq: 30}}
