# The seed paper's three horseshoe cases between terminals in the first and last droplet
# (electrodes: end_droplets) instead of end faces that cut two or three droplets each. The box is
# lengthened by the margin, so no droplet reaches a grip. At 1 and 2 periods the pattern G of
# `lmee report pattern` must agree with that of jobs/pattern-horseshoe.yaml (same h, same steps)
# if the ends do not interact: a check of both, since the two jobs share no end arrangement. In
# uniaxial tension and in plane strain (jobs/pattern-horseshoe-plane-strain.yaml).
#   lmee run jobs/pattern-horseshoe-end-droplets.yaml
#   lmee report pattern --job pattern-horseshoe-end-droplets --job pattern-horseshoe \
#       --job pattern-horseshoe-plane-strain
name: pattern-horseshoe-end-droplets
geometry: {family: horseshoe, electrodes: end_droplets}
loading: {lambda_max: 1.2, steps: 2}
mesh: {h: 0.4}
sweep:
  zip:
    k1: [1.7, 1.7, 1.7]
    k2: [1.7, 1.9, 1.9]
    theta1: [90.0, 60.0, 50.0]
    theta2: [80.0, 40.0, 25.0]
  grid:
    loading.mode: [uniaxial, plane_strain]
    periods: [1, 2]
