# AWAC on ReachWithObstacleV0, learning from demos.num_offline_demos pool demos given up front.
# Merged over configs/defaults.yaml; holds only what differs from it.
env:
  task: ReachWithObstacleV0

method:
  name: awac
