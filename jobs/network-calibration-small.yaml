# A small link-law calibration that runs in about half an hour on one core (coarse mesh h = 0.4 R,
# λ to 1.5 in 3 steps, 7 k × 5 θ = 35 runs); the fit holds back θ = 30° and 60°.
# k reaches down to 0.3 because two links in three of the random clusters (penetrable
# droplets at φ = 0.3–0.4) have k < 1.5: a law calibrated from k = 1.5 only is clamped there.
#   lmee submit jobs/network-calibration-small.yaml && lmee submit jobs/network-contact-small.yaml
#   nice -n 10 lmee worker --idle-exit
#   lmee network fit --job network-calibration-small --job network-contact-small
name: network-calibration-small
description: Coarse link-law calibration (pair scenes, h = 0.4 R).
geometry: {family: pair, a_min: 0.3, gap: 2.5, margin: 2.5}
loading: {lambda_max: 1.5, steps: 3}
mesh: {h: 0.4, neck_fillet: 0.15}
solver: {mechanics: direct}
sweep:
  grid:
    k: [0.3, 0.6, 0.9, 1.2, 1.5, 1.7, 1.9]
    theta: [0, 30, 45, 60, 90]
