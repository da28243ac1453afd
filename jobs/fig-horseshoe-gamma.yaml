# Seed paper: its three horseshoe cases (docs/theory/geometry.md), taken in step (zip):
#   ℓ1/R = ℓ2/R = 1.7, θ1 = 90°, θ2 = 80°  → γ = 0.68
#   ℓ1/R = 1.7, ℓ2/R = 1.9, θ1 = 60°, θ2 = 40° → γ = 1.47
#   ℓ1/R = 1.7, ℓ2/R = 1.9, θ1 = 50°, θ2 = 25° → γ = 2.02
name: fig-horseshoe-gamma
geometry: {family: horseshoe, periods: 1}
loading: {lambda_max: 2.0, steps: 10}
mesh: {h: 0.3}
sweep:
  zip:
    k1: [1.7, 1.7, 1.7]
    k2: [1.7, 1.9, 1.9]
    theta1: [90.0, 60.0, 50.0]
    theta2: [80.0, 40.0, 25.0]
