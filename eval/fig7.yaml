# Fig. 7 of the paper (§IV-B): replay success of alpha-1 and Co-GAIL during training, mean and 95%
# confidence band over training seeds. The paper trains 500 epochs (here: updates of 6000 env steps),
# evaluates every 30 and reports that alpha-1 rises faster (120-300) and that both end level (>= 360).
name: fig7
kind: curves
title: "Fig. 7: replay success of alpha-1 and Co-GAIL during training"
caption: >
  Replay success on the held-out demonstrations, evaluated by the trainer every `env_eval_freq`
  updates (`replay_success` in each run's metrics.jsonl); lines are the mean over seeds, bands the
  95% t-interval.
metric: replay_success
reference: scripted_replay
env: fetch_quest
variants:
  - {label: Co-GAIL, policy: cogail}
  - {label: alpha-1, policy: cogail_alpha1}
budgets:
  tiny: {budget: tiny, dataset: fetch_quest_tiny, seeds: 2}
  small: {budget: small, dataset: fetch_quest, seeds: 3}
  medium: {budget: paper, dataset: fetch_quest, seeds: 2, train: {total_env_steps: 1500000, env_eval_freq: 25}}
  paper: {budget: paper, dataset: fetch_quest, seeds: 5, train: {total_env_steps: 3000000, env_eval_freq: 30}}
