# DDPGfD-BC (Nair et al., 2018) on ReachWithObstacleV0, learning from demos.num_offline_demos
# pool demos given up front, with the shared [learner] networks and rates (published: 3 x 256
# layers, lr 1e-3, 128 demo rows of 1024; override learner.* to match) and [ddpgfd_bc].
# Merged over configs/defaults.yaml; holds only what differs from it.
env:
  task: ReachWithObstacleV0

method:
  name: ddpgfd_bc
