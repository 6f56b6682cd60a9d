# The paper's method (Algorithm 1) on ReachWithObstacleV0 with the paper's hyperparameters
# (N_eval 10, N_train 20, w 0.7, delta_g 10, N_d 10: configs/defaults.yaml [curriculum]).
# Merged over configs/defaults.yaml; holds only what differs from it.
env:
  task: ReachWithObstacleV0

method:
  name: clfd
