# Seed paper, patterns side by side: square-wave paths with γ = p/m from 0.5 to 3.
name: fig-patterns-rectangular
geometry: {family: rectangular, k: 1.7, periods: 1}
loading: {lambda_max: 2.0, steps: 10}
mesh: {h: 0.3}
sweep:
  zip:
    m: [2, 1, 2, 1, 1]
    p: [1, 1, 3, 2, 3]
