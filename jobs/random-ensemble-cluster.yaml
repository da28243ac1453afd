# A realistic random-cluster ensemble for a cluster: 5 volume fractions around the percolation
# threshold of penetrable spheres (φc ≈ 0.29) × 32 seeds = 160 runs of ~100–250 backbone
# droplets each, to λ = 1.5. Per run, at h = 0.3 R: ~1–3 M mechanics dofs (iterative solver)
# and ~0.3–0.6 M electrostatic dofs; several core-hours per run.
#   lmee submit jobs/random-ensemble-cluster.yaml --db postgresql+psycopg://lmee@db-host/lmee
#   lmee slurm submit jobs/random-ensemble-cluster.yaml ...   # see docs/guide/cluster.md
#   lmee query --stats --job random-ensemble-cluster
name: random-ensemble-cluster
description: Penetrable random droplets in a 12 R cube, φ = 0.30-0.40, 32 seeds per point.
geometry:
  family: random
  Lx: 12.0
  Ly: 12.0
  Lz: 12.0
  process: penetrable
  margin: 2.0
loading: {lambda_max: 1.5, steps: 5}
mesh: {h: 0.3, h_far: 1.5}
solver: {mechanics: auto, timeout_s: 86400}
sweep:
  grid:
    phi: [0.30, 0.325, 0.35, 0.375, 0.40]
seeds: {start: 0, count: 32}
