# EARLY as in Hou et al. 2024 and its public code: SAC-v1 (a state-value network with a Polyak
# target, twin soft Q networks, tanh-Gaussian policy, fixed entropy weight 1, no policy
# regulariser), 2x256 MLPs without LayerNorm, Adam lr 3e-4 for all networks, gamma 0.99, target
# tau 0.01, batch 128 of which 64 demo rows; one update per env step, demo steps included; a
# query decision after every episode, with the critics after its updates, and a queried demo
# trained on before the next episode (one episode per iteration).
# docs/RESULTS.md lists what differs.
# Merged over configs/defaults.yaml before a run's own file and overrides (clfd_jax.config.load_config).
early:
  learner: sac
train:
  episodes_per_iteration: 1
learner:
  policy_hidden: [256, 256]
  critic_hidden: [256, 256]
  num_critics: 2
  layer_norm: false
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  discount: 0.99
  tau: 0.01
  batch_size: 128
  demo_fraction: 0.5
sac:
  alpha: 1.0
  policy_reg: 0.0
