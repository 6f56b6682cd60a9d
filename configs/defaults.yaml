# Every config key at its default, written from clfd_jax/schema.py (each key's type, range and help
# are there) by `python -m clfd_jax.schema --write-defaults`; tests/test_config.py checks that the
# two agree. Other files in configs/ are merged over this one and hold only what differs.

# Where a run writes, how long it runs and how often it evaluates (step counts are env steps).
run:
  name: null
  seed: 0
  out_dir: runs
  total_env_steps: 200000
  eval_every: 1000
  eval_episodes: 20
  checkpoint_every: 10000

# The task and its physics.
env:
  task: ReachWithObstacleV0
  physics: default

# The learning method, and the learners the baselines train (the protocol).
method:
  name: awac
  protocol: paper

# The task's demo pool and the demos given to the learner up front.
demos:
  pool_size: 60
  num_offline_demos: 10
  noise: null
  speed: null
  pool_path: null

# clfd's learner (AWAC, LayerNorm critics, balanced batches); under protocol paper each baseline's
# own settings are merged over it (configs/protocols/paper/).
learner:
  policy_hidden: [256, 256, 256, 256]
  critic_hidden: [256, 256]
  num_critics: 2
  layer_norm: true
  weighting: softmax
  max_weight: 100.0
  lam: 0.3
  actor_lr: 0.0003
  critic_lr: 0.0003
  discount: 0.99
  tau: 0.005
  policy_weight_decay: 0.0001
  batch_size: 1024
  demo_fraction: 0.5
  utd: 1
  buffer_capacity: 1000000
  offline_updates: 0
  offline_batch_size: null

# How training roll-outs are batched.
train:
  episodes_per_iteration: 20
  rollout_chunk: 0

# Method clfd (the paper's Algorithm 1); early reads demo_budget and demonstrator.
curriculum:
  n_eval: 10
  n_train: 20
  w: 0.7
  delta_g: 10
  demo_budget: 10
  query_every: 5
  radius: null
  max_candidates: 16
  arc_samples: null
  query_rule: uniform
  push_hand: centre
  base_start: random
  demonstrator: pool
  max_stage: null
  count_eval_steps: true
  update_on_eval: false
  base_candidate: added
  line_width: 0.05
  fixed_eval_starts: false
  score_at_w: mastered
  budget_counts_base: false
  disk_draw: area

# Method early (EARLY, Hou et al. 2024).
early:
  rho: 0.3
  pool_size: 20
  learner: awac

# early.learner=sac: SAC-v1 (Haarnoja et al. 2018a) as EARLY's code runs it; networks and rates:
# [learner].
sac:
  alpha: 1.0
  policy_reg: 0.001

# Method ddpgfd_bc (DDPGfD-BC, Nair et al. 2018); networks and rates: [learner].
ddpgfd_bc:
  lambda1: 0.001
  exploration_std: 0.1
  random_eps: 0.0
  action_l2: 0.0
  target_low: null
  target_high: null

# demonstrator=human: the teacher's page (clfd_jax/human, docs/HUMAN_STUDY.md).
human:
  host: 127.0.0.1
  port: 8765
  token: null
  rate: 25.0
  max_attempts: 20
