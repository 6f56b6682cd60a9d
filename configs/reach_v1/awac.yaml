# AWAC on ReachWithObstacleV1, learning from demos.num_offline_demos pool demos given up front.
# Merged over configs/defaults.yaml; holds only what differs from it.
env:
  task: ReachWithObstacleV1

method:
  name: awac
