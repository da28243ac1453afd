# Sawtooth parameters with G = 1.0 ± 0.05 in plane strain (loading.mode: plane_strain: the
# sample is held at its width, as a wide sheet is, and thins in its thickness only). The same
# search as sawtooth-g1.yaml, whose uniaxial chain does not get below G = 1.34 inside its bounds
# (docs/optimize.md, "Studies").
#   lmee optimize jobs/optimize/sawtooth-g1-plane-strain.yaml --db sqlite:///opt.db
name: opt-sawtooth-g1-plane-strain
description: >
  Sawtooth chain of 4 links in plane strain: the spacing k and the angle θ that give a gauge
  factor of 1.0. Rounded necks (ρ = 0.15 R), a_min = 0.3 R.
geometry: {family: sawtooth, k: 1.7, theta: 40, n: 4, a_min: 0.3}
loading: {lambda_max: 1.1, steps: 1, mode: plane_strain}
mesh: {h: 0.4, neck_fillet: 0.15}
outputs: {error_estimate: two_level}
free:
  k: {low: 1.5, high: 1.95}
  theta: {low: 15, high: 80}
objective: {kind: gauge_factor, target: 1.0, tolerance: 0.05}
constraints: {adjusted_pairs: forbid}
budget: {evaluations: 30, wall_time_s: 7200}
optimizer: {seed: 0, batch: 2}
