# Validation of the network model on the paper's three horseshoes (γ = 0.68, 1.47, 2.02), both
# models, with the default rounded necks. λ to 1.3: the γ = 0.68 horseshoe loses stability at
# λ ≈ 1.33 in the finite elements, so a validation to 1.5 would have no finite-element curve.
#   lmee submit jobs/network-validation-horseshoe.yaml && nice -n 10 lmee worker --idle-exit
#   lmee network validate --job network-validation-horseshoe --law affine
name: network-validation-horseshoe
description: The paper's horseshoes with both models (FEM and network, affine law), λ to 1.3.
geometry: {family: horseshoe, periods: 1, a_min: 0.3}
loading: {lambda_max: 1.3, steps: 3}
mesh: {h: 0.4}
solver: {mechanics: direct}
sweep:
  zip:
    k1: [1.7, 1.7, 1.7]
    k2: [1.7, 1.9, 1.9]
    theta1: [90.0, 60.0, 50.0]
    theta2: [80.0, 40.0, 25.0]
  grid:
    solver.model: [fem, network]
