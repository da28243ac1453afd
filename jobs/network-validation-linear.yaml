# Network model against the finite elements on the same scenes: one job, both models (a sweep
# over solver.model). Straight chains k = 1.5, 1.7, 1.9 (4 links), rounded necks ρ = 0.15 R.
#   lmee submit jobs/network-validation-linear.yaml && nice -n 10 lmee worker --idle-exit
#   .venv/bin/python bench/network_validation.py --job network-validation-linear --law LAW
name: network-validation-linear
description: Linear k-sweep with both models (FEM and network, affine law).
geometry: {family: linear, n: 4, a_min: 0.3}
loading: {lambda_max: 1.5, steps: 5}
mesh: {h: 0.4, neck_fillet: 0.15}
solver: {mechanics: direct}
sweep:
  grid:
    k: [1.5, 1.7, 1.9]
    solver.model: [fem, network]
