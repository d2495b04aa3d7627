# Fig. 10 of the paper (§IV-C): the role-switching robot (alpha-2: detector + one alpha-1 policy per role)
# against an upper bound told the true role and robots that keep one role. Each run is the whole recipe,
# `cogail train policy=cogail_role_switch`: one policy on all the demos, fine-tuned per role, and the
# detector. The robots play the scripted human (noise seeds the dataset never used), who reacts to the
# robot; `partner: replay` replays the held-out demos instead, whose open-loop human caps any robot
# near the scripted demonstrator's own 52%. From the medium budget on, the detector learns from
# fetch_quest_large (4x the train demos, the same held-out split): on fetch_quest's 120 it misses 1-4
# of the 60 held-out episodes.
name: fig10
kind: role_switch
title: "Fig. 10: role switch vs upper bound vs fixed roles"
caption: >
  Success with the scripted human (the budget's partner_episodes per strategy label, each strategy's
  role from the held-out split), pooled over training seeds; error bars are 95% Wilson intervals over
  the episodes, the table adds the 95% t-interval over seeds.
env: fetch_quest
partner: scripted
# The second variant is the same recipe beyond the paper (docs/results.md, "Beyond the paper"): cloning
# and self-play on ψ's codes, and role policies that act at a faster pace and leave a frozen game.
variants:
  - {label: alpha-2, policy: cogail_role_switch}
  - label: alpha-2, beyond the paper
    policy: cogail_role_switch
    train:
      policy.bc_code: psi
      z_prior: expert
      policy.unstick_noise: 5.0
      policy.action_gain: 1.2
      policy.z_seed: 0
budgets:
  tiny:
    budget: tiny
    dataset: fetch_quest_tiny
    seeds: 1
    partner_episodes: 2
    train: {detector.epochs: 3, detector.device: cpu}
  small: {budget: small, dataset: fetch_quest, seeds: 2, partner_episodes: 50}
  medium:
    budget: paper
    dataset: fetch_quest
    seeds: 2
    partner_episodes: 50
    train: {total_env_steps: 1500000, env_eval_freq: 25, detector_dataset: fetch_quest_large}
  paper:
    budget: paper
    dataset: fetch_quest
    seeds: 5
    partner_episodes: 100
    train:
      total_env_steps: 3000000
      env_eval_freq: 25
      fine_tune_env_steps: 600000
      detector_dataset: fetch_quest_large
