# A small random-cluster ensemble: 2 volume fractions × 5 seeds = 10 runs, a few minutes on 2 cores
# (small boxes, coarse mesh, λ to 1.2 in 2 steps). Non-percolating samples are results too: they
# lower the percolation probability and stay out of the G/ΔΩ statistics.
#   lmee run jobs/random-ensemble-small.yaml --db sqlite:////tmp/ens.db
#   lmee query --stats --db sqlite:////tmp/ens.db          # per φ: p_perc, G, γ_path, τ, ΔΩ/Ω0
#   lmee report gamma --db sqlite:////tmp/ens.db --out report/
name: random-ensemble-small
description: Penetrable random droplets in a 5 × 4 × 4 R box at φ = 0.3 and 0.4, seeds 0-4.
geometry:
  family: random
  Lx: 5.0
  Ly: 4.0
  Lz: 4.0
  process: penetrable
  margin: 1.0
loading: {lambda_max: 1.2, steps: 2}
mesh: {h: 0.6, h_far: 1.5}
solver: {mechanics: direct}
sweep:
  grid:
    phi: [0.3, 0.4]
seeds: {start: 0, count: 5}
