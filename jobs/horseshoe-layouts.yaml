# Horseshoe layouts that all match the seed paper's γ formula and its three γ values: the five
# orders of the four links within a half-period that are valid for all three cases (up to
# reversing the path), with mirrored or repeated half-periods, at 1 and 2 periods, between
# terminals in the end droplets. `lmee report pattern` gives each layout's pattern G. A screen:
# h = 0.5 R and one load step to λ = 1.1 (the G of the first step); the discretisation error of
# the pattern G at this h is measured on the default layout against jobs/pattern-horseshoe-end-droplets.yaml.
#   lmee run jobs/horseshoe-layouts.yaml
#   lmee report pattern --job horseshoe-layouts
name: horseshoe-layouts
geometry: {family: horseshoe, electrodes: end_droplets}
loading: {lambda_max: 1.1, steps: 1}
mesh: {h: 0.5}
sweep:
  zip:
    k1: [1.7, 1.7, 1.7]
    k2: [1.7, 1.9, 1.9]
    theta1: [90.0, 60.0, 50.0]
    theta2: [80.0, 40.0, 25.0]
  grid:
    link_order: [ABCD, ABDC, ACBD, CABD, CBAD]
    halves: [mirrored, repeated]
    periods: [1, 2]
