# Validation of the network model on sawtooth chains (k = 1.7, θ = 20°…50°, 4 links), both models.
#   lmee submit jobs/network-validation-sawtooth.yaml && nice -n 10 lmee worker --idle-exit
#   lmee network validate --job network-validation-sawtooth --law affine
name: network-validation-sawtooth
description: Sawtooth with both models (FEM and network, affine law).
geometry: {family: sawtooth, k: 1.7, n: 4, a_min: 0.3}
loading: {lambda_max: 1.5, steps: 5}
mesh: {h: 0.4, neck_fillet: 0.15}
solver: {mechanics: direct}
sweep:
  grid:
    theta: [20, 30, 40, 50]
    solver.model: [fem, network]
