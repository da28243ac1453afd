# Meander (horseshoe) path: ℓ1/R = ℓ2/R = 1.7, θ1 = 90°, θ2 = 80° (family γ = 0.68).
name: horseshoe
geometry: {family: horseshoe, k1: 1.7, k2: 1.7, theta1: 90.0, theta2: 80.0, periods: 1}
loading: {lambda_max: 2.0, steps: 10}
mesh: {h: 0.3}
