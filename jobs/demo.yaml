# The demo job of the README: two cheap linear chains, a few minutes on 2 cores in all.
#   lmee run jobs/demo.yaml
name: demo
description: Straight three-droplet chains at two spacings (Pouillet-like response expected).
geometry:
  family: linear
  n: 2            # links (three droplets)
loading:
  lambda_max: 1.5
  steps: 5
mesh:
  h: 0.5          # element size at the liquid-metal surface, in R
  h_far: 1.0
sweep:
  grid:
    k: [1.5, 1.7]  # spacing ℓ/R
