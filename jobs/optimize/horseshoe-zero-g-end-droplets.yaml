# The horseshoe with the smallest |G| between terminals in its end droplets
# (geometry.electrodes: end_droplets) instead of end faces that cut two or three droplets each
# and short the links between them: a one-period sample of the seed paper's γ = 0.68 layout has
# G = 0.02 there against 0.48 between end faces (docs/paper.md). Same free parameters and
# confirmation as horseshoe-zero-g.yaml, 30 screening runs in batches of 2 (start two workers, or
# one besides the optimiser's own), but candidates whose droplets the near-tangent rule
# moves are allowed: the paper's γ = 0.68 case is one of them (two pairs per half-period).
#   lmee optimize jobs/optimize/horseshoe-zero-g-end-droplets.yaml --db sqlite:///opt.db
name: opt-horseshoe-zero-g-end-droplets
description: >
  One-period horseshoe meander between end-droplet terminals: the spacings k1, k2 and angles
  θ1, θ2 with the smallest |G| (a strain-insensitive conductor). Default rims and a_min.
geometry: {family: horseshoe, k1: 1.7, k2: 1.7, theta1: 90, theta2: 80, periods: 1,
           electrodes: end_droplets}
loading: {lambda_max: 1.1, steps: 1}
mesh: {h: 0.3}
outputs: {error_estimate: two_level}
free:
  k1: {low: 1.5, high: 1.9}
  k2: {low: 1.5, high: 1.9}
  theta1: {low: 30, high: 150}
  theta2: {low: 0, high: 85}
objective: {kind: min_abs_gauge_factor, tolerance: 0.05}
constraints: {adjusted_pairs: allow}
screen:
  overrides: {mesh: {h: 0.4}, outputs: {error_estimate: none}}
  evaluations: 30
  confirm: 1
budget: {evaluations: 1, wall_time_s: 9000}
optimizer: {seed: 0, batch: 2}
