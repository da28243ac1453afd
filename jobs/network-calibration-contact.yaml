# Electrode contact law of the network model: one droplet cut by the face x = 0 (centre at x = h),
# resistance from the face to the droplet's mid-plane terminal, to λ = 1.5 (4 runs).
name: network-calibration-contact
description: Contact law of the network model (a droplet cut by the electrode face).
geometry: {family: contact, a_min: 0.3, gap: 3.0, margin: 3.0}
loading: {lambda_max: 1.5, steps: 5}
mesh: {h: 0.3, neck_fillet: 0.15}
sweep:
  grid:
    h: [0.2, 0.4, 0.6, 0.8]
