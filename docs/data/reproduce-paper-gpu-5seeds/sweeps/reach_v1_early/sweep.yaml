grid:
  name: reach_v1_early
  config: null
  overrides:
  - env.task=reach_v1
  - method.name=early
  - run.total_env_steps=100000
  - method.protocol=paper
  - train.rollout_chunk=10
  grid:
    run.seed:
    - 0
    - 1
    - 2
    - 3
    - 4
static_config:
  run:
    name: null
    seed: 0
    out_dir: runs
    total_env_steps: 100000
    eval_every: 1000
    eval_episodes: 20
    checkpoint_every: 10000
  env:
    task: ReachWithObstacleV1
    physics: default
  method:
    name: early
    protocol: paper
  demos:
    pool_size: 60
    num_offline_demos: 10
    noise: null
    speed: null
    pool_path: null
  learner:
    policy_hidden:
    - 256
    - 256
    critic_hidden:
    - 256
    - 256
    num_critics: 2
    layer_norm: false
    weighting: softmax
    max_weight: 100.0
    lam: 0.3
    actor_lr: 0.0003
    critic_lr: 0.0003
    discount: 0.99
    tau: 0.01
    policy_weight_decay: 0.0001
    batch_size: 128
    demo_fraction: 0.5
    utd: 1
    buffer_capacity: 1000000
    offline_updates: 0
    offline_batch_size: null
  train:
    episodes_per_iteration: 1
    rollout_chunk: 10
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
  early:
    rho: 0.3
    pool_size: 20
    learner: sac
  sac:
    alpha: 1.0
    policy_reg: 0.0
  ddpgfd_bc:
    lambda1: 0.001
    exploration_std: 0.1
    random_eps: 0.0
    action_l2: 0.0
    target_low: null
    target_high: null
  human:
    host: 127.0.0.1
    port: 8765
    token: null
    rate: 25.0
    max_attempts: 20
settings:
  segment_points: 11
  max_batch: null
  processes: 1
  devices: 1
