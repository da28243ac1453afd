# Junctions on the axis joined through two branch droplets at ±ℓ sin θ; γ = cot θ.
name: diamond
geometry: {family: diamond, k: 1.7, theta: 45.0, n: 2}
loading: {lambda_max: 2.0, steps: 10}
mesh: {h: 0.3}
