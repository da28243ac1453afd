# Horseshoe parameters that minimise |G| (docs/optimize.md, "Studies").
#   lmee optimize jobs/optimize/horseshoe-zero-g.yaml
# Screening on h = 0.4 R without an error estimate (there the two-level estimate is refused:
# the h = 0.8 R mesh is no coarser, neck refinement sets both), then the best screened point
# on h = 0.3 R with the two-level estimate (h = 0.6 R), so the answer carries its error.
# (10 screening runs and one confirmation: what fits in two hours on a shared 2-core machine.)
name: opt-horseshoe-zero-g
description: >
  One-period horseshoe meander: the spacings k1, k2 and angles θ1, θ2 with the smallest |G|
  (a strain-insensitive conductor). Rounded necks (ρ = 0.15 R), a_min = 0.3 R.
geometry: {family: horseshoe, k1: 1.7, k2: 1.7, theta1: 90, theta2: 20, periods: 1, a_min: 0.3}
loading: {lambda_max: 1.1, steps: 1}
mesh: {h: 0.3, neck_fillet: 0.15}
outputs: {error_estimate: two_level}
free:
  k1: {low: 1.5, high: 1.9}
  k2: {low: 1.5, high: 1.9}
  theta1: {low: 30, high: 150}
  theta2: {low: 0, high: 85}
objective: {kind: min_abs_gauge_factor, tolerance: 0.05}
constraints: {adjusted_pairs: forbid}
screen:
  overrides: {mesh: {h: 0.4}, outputs: {error_estimate: none}}
  evaluations: 10
  confirm: 1
budget: {evaluations: 1, wall_time_s: 9000}
optimizer: {seed: 0, batch: 1}
