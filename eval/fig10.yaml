# Fig. 10 of the paper (§IV-C): the role-switching robot (alpha-2: detector + one alpha-1 policy per role)
# against an upper bound told the true role and robots that keep one role, replaying the held-out
# demonstrations of both roles. Each run is the whole recipe, `cogail train policy=cogail_role_switch`.
name: fig10
kind: role_switch
title: "Fig. 10: role switch vs upper bound vs fixed roles"
caption: >
  Replay success on the held-out demonstrations (the human half open-loop, both roles), pooled over
  training seeds; error bars are 95% Wilson intervals over the episodes, the table adds the 95%
  t-interval over seeds.
env: fetch_quest
variants:
  - {label: alpha-2, policy: cogail_role_switch}
budgets:
  tiny: {budget: tiny, dataset: fetch_quest_tiny, seeds: 1, train: {detector.epochs: 3, detector.device: cpu}}
  small: {budget: small, dataset: fetch_quest, seeds: 2}
  medium: {budget: paper, dataset: fetch_quest, seeds: 2, train: {total_env_steps: 1500000, env_eval_freq: 25}}
  paper: {budget: paper, dataset: fetch_quest, seeds: 5, train: {total_env_steps: 3000000, env_eval_freq: 30}}
