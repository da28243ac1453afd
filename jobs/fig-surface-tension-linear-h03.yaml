# Mesh check of fig-surface-tension-linear.yaml: the same chain at h = 0.3 R for γ_s/(μR) = 0 and
# 0.1 (pre-loaded) and 1 (relaxed); G within 1e-3 of the h = 0.4 R runs (docs/surface-tension.md).
#   nice -n 10 lmee run jobs/fig-surface-tension-linear-h03.yaml
name: fig-surface-tension-linear-h03
geometry: {family: linear, k: 1.7, n: 4, radius: 1.0e-5}
material: {mu: 1.0e+5}
loading: {lambda_max: 1.3, steps: 3}
mesh: {h: 0.3}
sweep:
  zip:
    material.surface_tension: [0.0, 0.1, 1.0]
    material.capillary_reference: [preloaded, preloaded, relaxed]
