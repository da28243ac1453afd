# Seed paper, patterns side by side: diamond networks over the same γ = cot θ range as the
# sawtooth figure (plot them together with: lmee report gamma --job fig-patterns-diamond
# --job fig-patterns-tetrahedral --job fig-patterns-pentahedral --job fig-patterns-rectangular).
name: fig-patterns-diamond
geometry: {family: diamond, k: 1.7, n: 2}
loading: {lambda_max: 2.0, steps: 10}
mesh: {h: 0.3}
sweep:
  grid:
    theta: [20.0, 30.0, 40.0, 50.0, 60.0]
