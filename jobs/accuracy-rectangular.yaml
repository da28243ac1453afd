# Convergence study (rectangular, m = p = 1): three meshes, h = 0.6, 0.4, 0.267 R (ratio 1.5), for
# `lmee report accuracy --job accuracy-rectangular` (observed order, Richardson value, error per level).
# One file per family: a job holds one family.
name: accuracy-rectangular
geometry: {family: rectangular, k: 1.7, m: 1, p: 1, periods: 1}
loading: {lambda_max: 1.2, steps: 2}
mesh: {h: 0.6}
convergence: {levels: 3, ratio: 1.5}
