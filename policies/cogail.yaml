# Co-GAIL on 2D-Fetch-Quest with the original code's hyper-parameters: a joint-action Gaussian policy on a
# 10-frame state history and a 2-D strategy code, Tanh MLPs of 64-64, L_z and L_a weighted 0.1.
type: cogail
history: 10
latent_dim: 2
actor_hidden: [64, 64]
critic_hidden: [64, 64]
psi_hidden: 64
log_std_init: 0.0
bc_weight: 1.0
lambda_z: 0.1
lambda_a: 0.1
optimizer_lr: 0.0003
optimizer_eps: 1.0e-5
optimizer_grad_clip_norm: 0.5
