# Sawtooth parameters with G = 1.0 ± 0.05 (docs/optimize.md, "Studies").
#   lmee optimize jobs/optimize/sawtooth-g1.yaml --batch 2
name: opt-sawtooth-g1
description: >
  Sawtooth chain of 4 links: the spacing k and the angle θ that give a gauge factor of 1.0
  (the seed paper reports G ≈ 1 at k = 1.7, θ = 40°). Rounded necks (ρ = 0.15 R), a_min = 0.3 R.
geometry: {family: sawtooth, k: 1.7, theta: 40, n: 4, a_min: 0.3}
loading: {lambda_max: 1.1, steps: 1}
mesh: {h: 0.4, neck_fillet: 0.15}
outputs: {error_estimate: two_level}
free:
  k: {low: 1.5, high: 1.95}
  theta: {low: 15, high: 80}
objective: {kind: gauge_factor, target: 1.0, tolerance: 0.05}
constraints: {adjusted_pairs: forbid}
budget: {evaluations: 30, wall_time_s: 7200}
optimizer: {seed: 0, batch: 2}
