# MA-GAIL baseline: Co-GAIL's co-policy and trainer without a strategy code (no psi, no L_z, no L_a).
type: ma_gail
history: 10
latent_dim: 0
actor_hidden: [64, 64]
critic_hidden: [64, 64]
log_std_init: 0.0
bc_weight: 1.0
lambda_z: 0.0
lambda_a: 0.0
optimizer_lr: 0.0003
optimizer_eps: 1.0e-5
optimizer_grad_clip_norm: 0.5
