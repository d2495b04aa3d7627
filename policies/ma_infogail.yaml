# MA-InfoGAIL baseline (a two-agent InfoGAIL, Li et al. 2017): Co-GAIL's co-policy and a 2-D code, no psi.
# A posterior Q(z | history, joint action) recovers each rollout episode's code; lambda_info * (log Q - log p)
# is added to the reward, Q is fitted to the rollouts. With a partner the robot asks Q about the last step.
type: ma_infogail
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
