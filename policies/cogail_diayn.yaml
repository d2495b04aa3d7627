# DIAYN baseline (Eysenbach et al. 2018) on Co-GAIL's co-policy: a skill discriminator q(z | state history)
# (no action, no psi) must tell each rollout episode's 2-D code from the states; lambda_info * (log q - log p)
# is added to GAIL's reward. With a partner the robot acts for q's code of the recent states.
type: cogail_diayn
history: 10
latent_dim: 2
actor_hidden: [64, 64]
critic_hidden: [64, 64]
posterior_hidden: 64
posterior_min_std: 0.05
log_std_init: 0.0
bc_weight: 1.0
lambda_z: 0.0
lambda_a: 0.0
lambda_info: 1.0
lambda_posterior: 1.0
optimizer_lr: 0.0003
optimizer_eps: 1.0e-5
optimizer_grad_clip_norm: 0.5
