# Random droplet clusters (penetrable spheres) at volume fraction φ, an ensemble of seeds per
# point; `lmee report gamma` pools the seeds (mean ± std of G against the path γ).
name: random
geometry:
  family: random
  Lx: 8.0
  Ly: 6.0
  Lz: 6.0
  process: penetrable
loading: {lambda_max: 1.5, steps: 5}
mesh: {h: 0.4}
sweep:
  grid:
    phi: [0.25, 0.35]
seeds: {start: 0, count: 5}
