# Convergence study (horseshoe, k1 = k2 = 1.7, θ1 = 90°, θ2 = 80°, one period): three meshes,
# h = 0.6, 0.4, 0.267 R (ratio 1.5), for `lmee report accuracy --job accuracy-horseshoe`.
# λ_max = 1.1 in one step (the other families go to 1.2 in two): on these meshes the horseshoe's
# second step needs cut-backs and ~40 Newton iterations, 5× the cost of the first.
name: accuracy-horseshoe
geometry: {family: horseshoe, k1: 1.7, k2: 1.7, theta1: 90.0, theta2: 80.0, periods: 1}
loading: {lambda_max: 1.1, steps: 1}
mesh: {h: 0.6}
convergence: {levels: 3, ratio: 1.5}
