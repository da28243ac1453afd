# Straight chain of overlapping droplets, centres (i·ℓ, 0, 0), ℓ = k·R.
name: linear
geometry: {family: linear, k: 1.7, n: 4}
loading: {lambda_max: 2.0, steps: 10}
mesh: {h: 0.3}
