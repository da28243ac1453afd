# Reference scene: one straight liquid-metal cylinder (Pouillet: ΔΩ/Ω0 = λ² − 1 exactly).
name: cylinder
geometry:
  family: cylinder
  r: 0.5          # cylinder radius r/R
  length: 6.0     # box length L/R
loading: {lambda_max: 2.0, steps: 10}
mesh: {h: 0.3}
