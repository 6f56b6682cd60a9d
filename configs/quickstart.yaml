# `python train.py` with no arguments: the AWAC baseline on ReachWithObstacleV0, sized to finish
# in about five minutes on a 2-core CPU. Differences from the paper's setting (configs/reach_v0/
# awac.yaml): smaller networks and batch (2x256 policy, batch 256 instead of 4x256 and 1024),
# 4 episodes per iteration, and a 15k-step budget instead of the paper's curve to 100k+.
run:
  total_env_steps: 15000
env:
  task: ReachWithObstacleV0
method:
  name: awac
learner:
  policy_hidden: [256, 256]
  batch_size: 256
train:
  episodes_per_iteration: 4
