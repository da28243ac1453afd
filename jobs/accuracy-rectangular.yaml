# Convergence study (rectangular, m = p = 1) for `lmee report accuracy --job accuracy-rectangular`:
# 2 nested levels — the level-0 gmsh mesh (h = 0.6 R at the liquid metal, h_far = 2 R)
# refined once more per level (h = 0.6, 0.3 R), the new surface nodes on
# the droplet, rim and box surfaces (rim cells ≤ ρ on every level, mesh.rim_size) — so
# each level contains the last and the estimate of
# Ω0, ΔΩ/Ω0 and G is discretisation error, not mesh noise (docs/accuracy.md).
# Two levels: the two-level nested estimate (order 2, as the three-level studies observe);
# a third level costs 8× the second.
# Rounded necks (ρ = 0.15 R, given explicitly so the study does not move with the default).
name: accuracy-rectangular
geometry: {family: rectangular, k: 1.7, m: 1, p: 1, periods: 1}
loading: {lambda_max: 1.2, steps: 2}
mesh: {h: 0.6, h_far: 2.0, neck_fillet: 0.15}
solver: {mechanics: direct}
convergence: {levels: 2, nested: true}
