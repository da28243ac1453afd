# As fig-surface-tension-horseshoe.yaml with the necks relaxed under surface tension at λ = 1
# (material.capillary_reference: relaxed); γ_s/(μR) = 0 is in that job.
#   nice -n 10 lmee run jobs/fig-surface-tension-horseshoe-relaxed.yaml
name: fig-surface-tension-horseshoe-relaxed
geometry: {family: horseshoe, periods: 1, radius: 1.0e-5}
material: {mu: 1.0e+5, capillary_reference: relaxed}
loading: {lambda_max: 1.3, steps: 3}
mesh: {h: 0.4}
sweep:
  grid:
    material.surface_tension: [0.1, 1.0, 10.0]
  zip:
    k1: [1.7, 1.7, 1.7]
    k2: [1.7, 1.9, 1.9]
    theta1: [90.0, 60.0, 50.0]
    theta2: [80.0, 40.0, 25.0]
