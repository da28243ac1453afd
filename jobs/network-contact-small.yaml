# Coarse contact-law calibration beside jobs/network-calibration-small.yaml (3 runs).
name: network-contact-small
description: Coarse contact-law calibration (contact scenes, h = 0.4 R).
geometry: {family: contact, a_min: 0.3, gap: 2.5, margin: 2.5}
loading: {lambda_max: 1.5, steps: 3}
mesh: {h: 0.4, neck_fillet: 0.15}
solver: {mechanics: direct}
sweep:
  grid:
    h: [0.25, 0.5, 0.75]
