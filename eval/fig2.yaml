# Fig. 2 of the paper (§I-II): the strategy spaces of MA-InfoGAIL, DIAYN and Co-GAIL side by side, Co-GAIL's
# the most separable, the motivation of alpha-1 (added here as the fourth). Each panel is a method's code of
# every held-out demonstration frame (psi for Co-GAIL and alpha-1, the posterior for MA-InfoGAIL, the skill
# discriminator for DIAYN); the table adds what the codes do when played: the share of a self-play grid of
# codes playing each strategy, and success with the scripted human per strategy. Co-GAIL's and alpha-1's
# runs are fig6's / fig7's at the budgets they share (tiny, small, paper).
name: fig2
kind: strategy_comparison
title: "Fig. 2: strategy spaces of MA-InfoGAIL, DIAYN, Co-GAIL and alpha-1"
caption: >
  Each point is a method's code of one held-out frame, from the last checkpoint of its first seed.
  Separability (mean over seeds): silhouette of the codes by label, k-NN accuracy cross-validated over
  held-out episodes, NMI of k-means clusters against the labels. Diversity: share of an 8 x 8 grid of
  codes whose robot plays each strategy in self-play. Partner: success with the scripted human.
env: fetch_quest
variants:
  - {label: MA-InfoGAIL, policy: ma_infogail}
  - {label: DIAYN, policy: cogail_diayn}
  - {label: Co-GAIL, policy: cogail}
  - {label: alpha-1, policy: cogail_alpha1}
budgets:
  tiny: {budget: tiny, dataset: fetch_quest_tiny, seeds: 2, partner_episodes: 2}
  small: {budget: small, dataset: fetch_quest, seeds: 3, partner_episodes: 20}
  medium:  # 150 updates of 6000 steps: where Co-GAIL's self-play has risen (FINDINGS), ~8 min a run
    budget: paper
    dataset: fetch_quest
    seeds: 3
    partner_episodes: 20
    train: {total_env_steps: 900000, env_eval_freq: 50}
  paper:
    budget: paper
    dataset: fetch_quest
    seeds: 5
    partner_episodes: 50
    train: {total_env_steps: 3000000, env_eval_freq: 30}
