# Validation of the network model on small random clusters (the FE ensembles' process: sequential
# penetrable placement with the near-tangent rule, a_min = 0.3 R), 3 φ × 8 seeds, both models,
# with the default rounded necks (a neck whose rim cannot exist gets a smaller one; each run's
# record lists them). Compared by: python bench/network_validation.py --db … --job network-validation-random --law affine
name: network-validation-random
description: Small random clusters with both models (FEM and network, affine law).
geometry: {family: random, Lx: 5.0, Ly: 4.0, Lz: 4.0, margin: 1.0, a_min: 0.3}
loading: {lambda_max: 1.5, steps: 5}
mesh: {h: 0.6, h_far: 1.5}
solver: {mechanics: direct}
sweep:
  grid:
    phi: [0.3, 0.35, 0.4]
    solver.model: [fem, network]
seeds: {start: 0, count: 8}
