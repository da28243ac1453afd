# Convergence study (straight cylinder; exact Ω0 = L/(σπr²)): three meshes, h = 0.6, 0.4, 0.267 R (ratio 1.5), for
# `lmee report accuracy --job accuracy-cylinder` (observed order, Richardson value, error per level).
# One file per family: a job holds one family.
name: accuracy-cylinder
geometry: {family: cylinder, r: 0.5, length: 6.0}
loading: {lambda_max: 1.2, steps: 2}
mesh: {h: 0.6}
convergence: {levels: 3, ratio: 1.5}
