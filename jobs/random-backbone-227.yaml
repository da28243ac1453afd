# The 227-droplet backbone of a 15 R cube at φ = 0.35 (seed 1: 381 droplets placed, 484 necks
# with a_min = 0.3 R), stretched to λ = 1.5: a single run sized for a cluster, not for a
# workstation. The mechanics uses the block-preconditioned FGMRES solver (MUMPS does not fit at
# this size); gmsh meshes the scene on rank 0 alone, so that rank needs the meshing memory
# whatever the rank count. Projected dofs, ranks, memory and hours: docs/guide/cluster.md, "One
# large random cluster". For about 1,000 backbone droplets: Lx = Ly = Lz = 26, seed 0 (988).
#   lmee submit jobs/random-backbone-227.yaml --db postgresql+psycopg://lmee@db-host/lmee
#   lmee slurm submit random-backbone-227 --nodes 2 --ntasks-per-node 32 --ranks-per-run 64 \
#       --time 12:00:00 --partition compute
name: random-backbone-227
description: The 227-droplet backbone of a 15 R random cube (φ = 0.35, seed 1) to λ = 1.5.
geometry:
  family: random
  Lx: 15.0
  Ly: 15.0
  Lz: 15.0
  phi: 0.35
  seed: 1
  process: penetrable
  margin: 1.0
loading: {lambda_max: 1.5, steps: 5}
mesh: {h: 0.2, h_far: 2.0}
solver: {mechanics: iterative, timeout_s: 43200}
