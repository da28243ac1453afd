# A network-model screen before the finite elements (docs/optimize.md, "Studies"): a sawtooth of
# 4 links with G = 1.5 ± 0.05, screened with the network model (solver.model: network, the
# affine link law: milliseconds a run), then the best 3 screened points and 10 more candidates
# with the finite elements. The network's G is not the finite elements' on a sawtooth
# (docs/network.md): the study measures what such a screen is worth.
#   lmee optimize jobs/optimize/sawtooth-g15-network-screen.yaml --db sqlite:///opt.db
name: opt-sawtooth-g15-network-screen
description: >
  Sawtooth chain of 4 links: k and θ with G = 1.5, network-model screen, finite-element answer.
geometry: {family: sawtooth, k: 1.7, theta: 40, n: 4}
loading: {lambda_max: 1.1, steps: 1}
mesh: {h: 0.4}
outputs: {error_estimate: two_level}
free:
  k: {low: 1.5, high: 1.95}
  theta: {low: 15, high: 80}
objective: {kind: gauge_factor, target: 1.5, tolerance: 0.05}
constraints: {adjusted_pairs: forbid}
screen:
  overrides: {solver: {model: network}, outputs: {error_estimate: none}}
  evaluations: 30
  confirm: 3
budget: {evaluations: 13, wall_time_s: 7200}
optimizer: {seed: 0, batch: 2}
