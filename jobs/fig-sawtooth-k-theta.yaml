# Seed paper: sawtooth chains, spacing k × angle θ (γ = cot θ).
name: fig-sawtooth-k-theta
geometry: {family: sawtooth, n: 4}
loading: {lambda_max: 2.0, steps: 10}
mesh: {h: 0.3}
sweep:
  grid:
    k: [1.5, 1.7, 1.9]
    theta: [20.0, 30.0, 40.0, 50.0, 60.0]
