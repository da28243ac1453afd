# A quick optimisation (about a minute on 2 cores): the sawtooth angle with the smallest |G| on a
# coarse two-link chain. The scene and budget of tests/optimize/test_acceptance.py; a grid of 11
# angles puts the optimum at θ = 45° (docs/optimize.md, "Acceptance test").
#   lmee optimize jobs/optimize/sawtooth-min-g-small.yaml
name: opt-sawtooth-min-g-small
geometry: {family: sawtooth, k: 1.7, theta: 45, n: 2, a_min: 0.1}
loading: {lambda_max: 1.1, steps: 1}
mesh: {h: 0.6, neck_fillet: 0}
free:
  theta: {low: 20, high: 70}
objective: {kind: min_abs_gauge_factor, tolerance: 0.000001}
budget: {evaluations: 8}
optimizer: {seed: 0}
