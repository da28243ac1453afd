# Validation of the network model on a sawtooth (k = 1.7, θ = 20°, 40°; 4 links), both models.
name: network-validation-sawtooth
description: Sawtooth with both models (FEM and network, affine law).
geometry: {family: sawtooth, k: 1.7, n: 4, a_min: 0.3}
loading: {lambda_max: 1.5, steps: 5}
mesh: {h: 0.4, neck_fillet: 0.15}
solver: {mechanics: direct}
sweep:
  grid:
    theta: [20, 40]
    solver.model: [fem, network]
