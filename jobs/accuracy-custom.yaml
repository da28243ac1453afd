# Convergence study (custom, three droplets): three meshes, h = 0.6, 0.4, 0.267 R (ratio 1.5), for
# `lmee report accuracy --job accuracy-custom` (observed order, Richardson value, error per level).
# One file per family: a job holds one family.
name: accuracy-custom
geometry: {family: custom, centres: [[0.0, 0.0, 0.0], [1.6, 0.4, 0.0], [3.2, 0.0, 0.0]]}
loading: {lambda_max: 1.2, steps: 2}
mesh: {h: 0.6}
convergence: {levels: 3, ratio: 1.5}
