# The horseshoe with the smallest |G| between end-droplet terminals, with G the slope at λ = 1,
# starting from known designs
# (two load steps to λ = 1.1, G from the quadratic through the three points) instead of the
# one-step secant of horseshoe-zero-g-end-droplets.yaml: the near-zero-G horseshoes have curved
# resistance curves (they first fall, then rise), so their secant over λ = 1 → 1.1 lies well
# above their slope at λ = 1. The start design begins with two known designs: the seed paper's
# γ = 0.68 case and the best point of the one-step study (docs/optimize.md); then Sobol and TPE.
# Twice the cost per candidate of the one-step study.
#   lmee optimize jobs/optimize/horseshoe-zero-g-end-droplets-2steps-seeded.yaml --db sqlite:///opt.db
name: opt-horseshoe-zero-g-end-droplets-2steps-seeded
description: >
  One-period horseshoe meander between end-droplet terminals: the spacings k1, k2 and angles
  θ1, θ2 with the smallest |G| at λ = 1 (a strain-insensitive conductor). Default rims and a_min.
geometry: {family: horseshoe, k1: 1.7, k2: 1.7, theta1: 90, theta2: 80, periods: 1,
           electrodes: end_droplets}
loading: {lambda_max: 1.1, steps: 2}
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
optimizer:
  seed: 0
  batch: 2
  start_points:
    - {k1: 1.7, k2: 1.7, theta1: 90, theta2: 80}
    - {k1: 1.659, k2: 1.667, theta1: 88.2, theta2: 74.3}
