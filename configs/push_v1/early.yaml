# EARLY (Hou et al., 2024) on PushWithObstacleV1: training episodes from rho_0; a demo is
# queried from the start of the most uncertain recent episode ([early]; demo budget and
# demonstrator: [curriculum]). Merged over configs/defaults.yaml; holds only what differs from it.
env:
  task: PushWithObstacleV1

method:
  name: early
