# `python train.py` with no arguments: the paper's method (clfd) on ReachWithObstacleV0, sized to
# finish in about six minutes on a 2-core CPU and show the curriculum learning. Differences from the
# paper's setting (`python train.py --task reach_v0 --method clfd`): a 2x256 policy and batch 256
# instead of 4x256 and 1024, and a 20k-step budget (the paper converges at ~22k).
run:
  total_env_steps: 20000
env:
  task: ReachWithObstacleV0
method:
  name: clfd
learner:
  policy_hidden: [256, 256]
  batch_size: 256
