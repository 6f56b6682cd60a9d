# The issue's sweep: w x delta_g x 3 seeds of clfd on ReachWithObstacleV0 (45 runs, one program).
#   python train.py sweep --grid configs/sweeps/reach_v0_w_delta_g.yaml
# The paper's setting of clfd on ReachWithObstacleV0, with networks and batch as in
# configs/quickstart.yaml (2 x 256 policy, batch 256).
overrides:
  - env.task=reach_v0
  - method.name=clfd
  - run.total_env_steps=40000
  - learner.policy_hidden=[256,256]
  - learner.batch_size=256
  - learner.buffer_capacity=200000
grid:
  curriculum.w: [0.5, 0.6, 0.7, 0.8, 0.9]
  curriculum.delta_g: [5, 10, 20]
  run.seed: [0, 1, 2]
