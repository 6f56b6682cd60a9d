# DDPGfD-BC as in Nair et al. 2018 and the OpenAI-baselines HER code it was built on: one critic
# and a deterministic actor, 3x256 each, no LayerNorm; Adam lr 1e-3 for both; batch 1024 of which
# 128 demo rows (lambda2 = 1/128); lambda1 = 1e-3 and the Q-filter; Polyak 0.95 (tau 0.05);
# gamma 0.98; exploration: Gaussian noise of std 0.2 and a uniform random action with
# probability 0.3; action L2 penalty 1.0 in the actor loss; TD targets clipped to the return range
# of the task's rewards, as the HER code's default clip_return does (there [-1/(1-gamma), 0] for
# its -1/0 rewards; here -1 a step, -1000 for a touch, +1000 for success: [-1120, 1000], 120
# steps of -1 and a touch undiscounted; null, null: unclipped, the ablation).
# docs/RESULTS.md lists what differs.
# Merged over configs/defaults.yaml before a run's own file and overrides (clfd_jax.config.load_config).
learner:
  policy_hidden: [256, 256, 256]
  critic_hidden: [256, 256, 256]
  num_critics: 1
  layer_norm: false
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  discount: 0.98
  tau: 0.05
  batch_size: 1024
  demo_fraction: 0.125
ddpgfd_bc:
  lambda1: 1.0e-3
  exploration_std: 0.2
  random_eps: 0.3
  action_l2: 1.0
  target_low: -1120.0
  target_high: 1000.0
