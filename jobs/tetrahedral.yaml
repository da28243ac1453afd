# As diamond with three branch droplets at 120° around the axis; γ = cot θ.
name: tetrahedral
geometry: {family: tetrahedral, k: 1.7, theta: 45.0, n: 2}
loading: {lambda_max: 2.0, steps: 10}
mesh: {h: 0.3}
