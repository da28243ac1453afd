# As diamond with four branch droplets at 90° around the axis; γ = cot θ.
name: pentahedral
geometry: {family: pentahedral, k: 1.7, theta: 45.0, n: 2}
loading: {lambda_max: 2.0, steps: 10}
mesh: {h: 0.3}
