# Convergence study (pentahedral, θ = 45°, n = 1): three meshes, h = 0.6, 0.4, 0.267 R (ratio 1.5), for
# `lmee report accuracy --job accuracy-pentahedral` (observed order, Richardson value, error per level).
# One file per family: a job holds one family.
name: accuracy-pentahedral
geometry: {family: pentahedral, k: 1.7, theta: 45.0, n: 1}
loading: {lambda_max: 1.2, steps: 2}
mesh: {h: 0.6}
convergence: {levels: 3, ratio: 1.5}
