# What surface tension does to the pattern G of the seed paper's three horseshoes: γ_s/(μR) = 1
# (for example γ_s = 0.5 N/m, μ = 100 kPa, R = 5 μm), at 1 and 2 periods. The necks first
# reshape under the tension (capillary_reference: relaxed): held in their cured shape by a dead
# pre-load they are unstable above γ_s/(μR) ≈ 0.3 with the default rims (docs/surface-tension.md).
# The same mesh and steps as jobs/pattern-horseshoe.yaml, which is the case without tension
# (dimensionless results do not depend on R and μ alone).
#   lmee run jobs/pattern-horseshoe-surface-tension.yaml
#   lmee report pattern --job pattern-horseshoe-surface-tension --job pattern-horseshoe
name: pattern-horseshoe-surface-tension
geometry: {family: horseshoe, radius: 5.0e-6}
material: {mu: 1.0e+5, surface_tension: 0.5, capillary_reference: relaxed}
loading: {lambda_max: 1.2, steps: 2}
mesh: {h: 0.4}
sweep:
  zip:
    k1: [1.7, 1.7, 1.7]
    k2: [1.7, 1.9, 1.9]
    theta1: [90.0, 60.0, 50.0]
    theta2: [80.0, 40.0, 25.0]
  grid:
    periods: [1, 2]
