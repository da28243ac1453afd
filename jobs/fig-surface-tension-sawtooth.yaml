# Surface tension of the liquid metal: gauge factor G against γ_s/(μR) ∈ {0, 0.1, 1, 10},
# for both reference states at λ = 1 (pre-loaded cured shape; necks relaxed under tension).
# μR = 1e5 Pa × 1e-5 m = 1 N/m, so surface_tension in N/m is γ_s/(μR). G comes from the first
# three steps (λ = 1.1, 1.2, 1.3), as in the λ_max = 2 figure jobs.
# The necks take the default rims (ρ = 0.15 R) and a_min = 0.3 R; h = 0.4 R keeps a run to
# about a minute on one core (wall times in docs/surface-tension.md).
#   nice -n 10 lmee run jobs/fig-surface-tension-sawtooth.yaml
#   lmee report capillary --job fig-surface-tension-sawtooth --out docs/figures
name: fig-surface-tension-sawtooth
geometry: {family: sawtooth, k: 1.7, theta: 40.0, n: 4, radius: 1.0e-5}
material: {mu: 1.0e+5}
loading: {lambda_max: 1.3, steps: 3}
mesh: {h: 0.4}
sweep:
  zip:
    material.surface_tension: [0.0, 0.1, 1.0, 10.0, 0.1, 1.0, 10.0]
    material.capillary_reference: [preloaded, preloaded, preloaded, preloaded, relaxed, relaxed, relaxed]
