# Validation of the network model on the paper's first horseshoe (γ = 0.68), both models, with the
# default rounded necks (rings of revolution, also where an end face cuts a neck).
name: network-validation-horseshoe
description: Horseshoe (1.7/1.7, 90°/80°) with both models (FEM and network, affine law).
geometry: {family: horseshoe, k1: 1.7, k2: 1.7, theta1: 90, theta2: 80, periods: 1, a_min: 0.3}
loading: {lambda_max: 1.5, steps: 5}
mesh: {h: 0.4}
solver: {mechanics: direct}
sweep:
  grid:
    solver.model: [fem, network]
