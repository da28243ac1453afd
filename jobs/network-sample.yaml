# Sample scale with the network model: Boolean penetrable droplets in a 60 R cube (about 2·10⁴
# droplets at φ = 0.35), φ from 0.30 to 0.50, monodisperse and lognormal radii (cv 0.3),
# 8 seeds each, λ to 2: 80 runs, a few seconds each.
#   lmee submit jobs/network-sample.yaml && lmee submit jobs/network-sawtooth-gamma.yaml
#   lmee worker --idle-exit
#   lmee report sample --job network-sample --job network-sawtooth-gamma --out report/
# For 10⁶ droplets use Lx = Ly = Lz = 213 (about 3 minutes a run, bench/network_scale.py).
name: network-sample
description: Sample-scale G against φ and radius spread, network model (affine link law).
geometry:
  family: random
  placement: boolean
  Lx: 60.0
  Ly: 60.0
  Lz: 60.0
  max_droplets: 2000000
solver: {model: network}
loading: {lambda_max: 2.0, steps: 10}
sweep:
  grid:
    phi: [0.30, 0.35, 0.40, 0.45, 0.50]
    radii:
      - {law: monodisperse}
      - {law: lognormal, mean: 1.0, cv: 0.3, min_radius: 0.3, max_radius: 3.0}
seeds: {start: 0, count: 8}
