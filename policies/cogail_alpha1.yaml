# alpha-1 (the paper's §III-C): Co-GAIL plus a strategy classifier (2 -> 8 -> 8 -> 4) on the codes psi infers
# for the demonstrations, trained against their 4 strategy labels with weight lambda_classifier (lambda_3).
type: cogail_alpha1
history: 10
latent_dim: 2
actor_hidden: [64, 64]
critic_hidden: [64, 64]
psi_hidden: 64
log_std_init: 0.0
bc_weight: 1.0
lambda_z: 0.1
lambda_a: 0.1
n_strategies: 4
classifier_hidden: 8
lambda_classifier: 1.0
optimizer_lr: 0.0003
optimizer_eps: 1.0e-5
optimizer_grad_clip_norm: 0.5
