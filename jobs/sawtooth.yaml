# Zig-zag chain; family γ = cot θ. k = 1.7, θ = 40° has G ≈ 1 in the seed paper.
name: sawtooth
geometry: {family: sawtooth, k: 1.7, theta: 40.0, n: 4}
loading: {lambda_max: 2.0, steps: 10}
mesh: {h: 0.3}
