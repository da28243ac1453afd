# Surface tension of the liquid metal: G against γ_s/(μR) ∈ {0, 0.1, 1, 10} for the seed
# paper's three horseshoe cases (γ = 0.68, 1.47, 2.02), the cured shape pre-loaded at λ = 1;
# fig-surface-tension-horseshoe-relaxed.yaml has the relaxed reference. μR = 1 N/m (see
# fig-surface-tension-linear.yaml). The necks take the default rims: each is rounded as far as
# it can be up to ρ = 0.15 R (neck_rims of each run records its ρ).
#   nice -n 10 lmee run jobs/fig-surface-tension-horseshoe.yaml
name: fig-surface-tension-horseshoe
geometry: {family: horseshoe, periods: 1, radius: 1.0e-5}
material: {mu: 1.0e+5}
loading: {lambda_max: 1.3, steps: 3}
mesh: {h: 0.4}
sweep:
  grid:
    material.surface_tension: [0.0, 0.1, 1.0, 10.0]
  zip:
    k1: [1.7, 1.7, 1.7]
    k2: [1.7, 1.9, 1.9]
    theta1: [90.0, 60.0, 50.0]
    theta2: [80.0, 40.0, 25.0]
