# AWAC as in Nair et al. 2020 (the paper: "the same network architectures ... as in the original
# work, along with the default hyperparameter values"): twin 2x256 critics without LayerNorm, a
# 4x256 Gaussian policy, lr 3e-4, policy weight decay 1e-4, gamma 0.99, Polyak 0.995, batch 1024
# drawn uniformly from D and R together (beta = D u R), lambda 0.3 with softmax weights, and the
# offline phase of the AWAC paper before online fine-tuning: 25,000 updates on the demos alone
# in batches of 128 (its code's dexterous-hand setting, q_num_pretrain2_steps and bc_batch_size;
# no env step counts for it). Only the four keys below
# differ from clfd's learner ([learner] in configs/defaults.yaml).
# Merged over configs/defaults.yaml before a run's own file and overrides (clfd_jax.config.load_config).
learner:
  layer_norm: false
  demo_fraction: null
  offline_updates: 25000
  offline_batch_size: 128
