# Link law of the network model: one neck (two linked droplets at angle θ to the stretch axis in a
# large elastomer box), resistance between the droplets' mid-plane terminals, to λ = 1.5.
# 3 k × 7 θ × 2 radius ratios = 42 runs. With the contact job beside it:
#   lmee submit jobs/network-calibration.yaml && lmee submit jobs/network-calibration-contact.yaml
#   lmee worker --idle-exit
#   lmee network fit --job network-calibration --job network-calibration-contact
# The rim ρ (mesh.neck_fillet) and a_min are given explicitly; the law records ρ as a fixed axis.
name: network-calibration
description: Link law of the network model over k, θ and the radius ratio (pair scenes).
geometry: {family: pair, a_min: 0.3, gap: 3.0, margin: 3.0}
loading: {lambda_max: 1.5, steps: 5}
mesh: {h: 0.3, neck_fillet: 0.15}
sweep:
  grid:
    k: [1.5, 1.7, 1.9]
    theta: [0, 15, 30, 45, 60, 75, 90]
    ratio: [0.6, 1.0]
