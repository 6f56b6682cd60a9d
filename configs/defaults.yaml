# Every config key with its default. Other files in configs/ are merged over this one and hold
# only what differs; `section.key=value` overrides on the command line come last.
# Help for each key: the field definitions in clfd_jax/schema.py. Step counts are env steps.

run:
  name: null               # null: <task>_<method>_s<seed>
  seed: 0
  out_dir: runs
  total_env_steps: 200000  # every step the method simulates counts (training, curriculum evaluation)
  eval_every: 1000
  eval_episodes: 20
  checkpoint_every: 10000

env:
  task: ReachWithObstacleV0  # an envs.names() entry or its short name (reach_v0, ...)
  physics: default         # envs.PHYSICS preset: default | lean | fast (fast: Reach only; Push needs default)

method:
  name: awac               # one of clfd_jax.config.METHODS
  protocol: paper          # paper: baselines on their own papers' learners (configs/protocols/paper/) | shared: all on [learner]

demos:
  pool_size: 60
  num_offline_demos: 10
  noise: null              # null: the task's human-like default
  speed: null              # null: the task's human-like default
  pool_path: null          # null: build the pool with the oracle

learner:                   # clfd's learner (AWAC + LayerNorm critics + balanced batches); under protocol
                           # paper the baselines' own settings are merged over it (configs/protocols/paper/)
  policy_hidden: [256, 256, 256, 256]
  critic_hidden: [256, 256]
  num_critics: 2
  layer_norm: true
  weighting: softmax       # softmax | clip
  max_weight: 100.0
  lam: 0.3
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  discount: 0.99
  tau: 0.005
  policy_weight_decay: 1.0e-4
  batch_size: 1024
  demo_fraction: 0.5       # null: uniform over D and R together (vanilla AWAC)
  utd: 1
  buffer_capacity: 1_000_000
  offline_updates: 0        # AWAC: updates on D alone before the first roll-out (protocol paper: AWAC's 25,000)
  offline_batch_size: null # AWAC: rows per offline-phase update; null: batch_size (protocol paper: AWAC's 128)

train:
  episodes_per_iteration: 20
  rollout_chunk: 0         # k > 0: roll-outs stop after the k-step chunk in which all their episodes ended (same results)

curriculum:                # method clfd (the paper's Algorithm 1); early reads demo_budget, demonstrator
  n_eval: 10
  n_train: 20
  w: 0.7
  delta_g: 10
  demo_budget: 10
  query_every: 5           # iterations: N_q = n N_train with n = 5, i.e. 100 episodes (the prototype; see its help)
  radius: null             # null: 0.10 m (Reach, EE) / 0.05 m (Push, cube)
  max_candidates: 16
  arc_samples: null        # null: 64 proposals (query_rule uniform) / 10 (farthest)
  query_rule: uniform      # uniform: uniform over the arc's valid part (the paper) | farthest: the prototype's rule
  push_hand: centre        # Push disks and queries: centre: the centre's hand offset, behind the cube where that touches it | behind | offset
  base_start: random       # random: base demo from a rho_0 start (the paper) | centre: the start line's centre
  demonstrator: pool       # pool | oracle | human (a person through clfd_jax.human; bare override demonstrator=human)
  max_stage: null          # null: g goes up to T_b (Algorithm 1); 1: only the easiest stage (a diagnostic)
  count_eval_steps: true   # clfd: candidate and post-update evaluation roll-outs count as env steps (all simulated steps do)
  # Where the authors' code differs from Algorithm 1 as written (all set by configs/variants/clfd_authors.yaml)
  update_on_eval: false    # true: evaluation steps also update the learner, one update each
  base_candidate: added    # added: Algorithm 1 | in_place: one base candidate moved on mastery, then the start line
  line_width: 0.05         # in_place: start-line candidate half-width and widening step (m)
  fixed_eval_starts: false # true: a candidate's evaluation starts are drawn once and reused
  score_at_w: mastered     # mastered: q >= w scores 1 | edge: q == w scores 3
  budget_counts_base: false  # true: N_d includes the base demo
  disk_draw: area          # area: uniform over the disk | radius: r ~ U(0, radius)

early:                     # method early (EARLY, Hou et al. 2024)
  rho: 0.3                 # 0.30-0.55 on EARLY's navigation tasks
  pool_size: 20
  learner: awac            # awac | sac (EARLY's own SAC-v1: [sac], networks and rates from [learner])

sac:                       # early.learner=sac (SAC-v1, Haarnoja et al. 2018a, as in EARLY's code)
  alpha: 1.0               # fixed entropy weight
  policy_reg: 1.0e-3       # weight of the policy's mean^2 and log_std^2 penalties

ddpgfd_bc:                 # method ddpgfd_bc (DDPGfD-BC, Nair et al. 2018); networks and rates: [learner]
  lambda1: 1.0e-3          # lambda2 = 1 / (demo rows per batch), not a key
  exploration_std: 0.1
  random_eps: 0.0          # probability of a uniform random training action (HER baselines: 0.3)
  action_l2: 0.0           # actor loss + lambda1 * action_l2 * mean(pi^2) (HER baselines: 1.0)
  target_low: null         # TD targets clipped to [target_low, target_high]; null: unbounded
  target_high: null        # (HER baselines: [-1/(1-gamma), 0]; these tasks' return range: about [-1120, 1000])

human:                     # demonstrator=human: the teleoperation interface (clfd_jax/human, docs/HUMAN_STUDY.md)
  host: 127.0.0.1          # localhost only; reach it from a laptop with `ssh -L 8765:localhost:8765 server`
  port: 8765               # 0: any free port
  token: null              # null: none on localhost; generated and printed for any other host
  rate: 25.0               # control steps per second shown (0.04 s per step: real time)
  max_attempts: 20         # attempts at one query before it is given up (the query is skipped)
