# AWAC on PushWithObstacleV0, learning from demos.num_offline_demos pool demos given up front.
# Merged over configs/defaults.yaml; holds only what differs from it.
env:
  task: PushWithObstacleV0

method:
  name: awac
