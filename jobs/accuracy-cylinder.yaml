# Convergence study (straight cylinder, r = 0.5 R, L = 6 R; exact Ω0 = L/(σπr²), ΔΩ/Ω0 = λ² − 1, G = 2) for `lmee report accuracy --job accuracy-cylinder`:
# 3 nested levels — the level-0 gmsh mesh (h = 0.6 R at the liquid metal, h_far = 2 R)
# refined once more per level (h = 0.6, 0.3, 0.15 R), the new surface nodes on
# the droplet, rim and box surfaces (rim cells ≤ ρ on every level, mesh.rim_size) — so
# each level contains the last and the estimate of
# Ω0, ΔΩ/Ω0 and G is discretisation error, not mesh noise (docs/accuracy.md).
# Three levels: Richardson with the observed order.
name: accuracy-cylinder
geometry: {family: cylinder, r: 0.5, length: 6.0}
loading: {lambda_max: 1.2, steps: 2}
mesh: {h: 0.6, h_far: 2.0}
solver: {mechanics: direct}
convergence: {levels: 3, nested: true}
