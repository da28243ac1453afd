# Seed paper: straight chains against the spacing k = ℓ/R (neck radius a = R·√(1 − k²/4)).
name: fig-linear-k-sweep
geometry: {family: linear, n: 4}
loading: {lambda_max: 2.0, steps: 10}
mesh: {h: 0.3}
sweep:
  grid:
    k: [1.5, 1.6, 1.7, 1.8, 1.9]
