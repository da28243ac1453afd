# The reference scene of the solver benchmark (linear chain, k = 1.7, four links, λ 1 → 2 in
# 10 steps, default mesh sizes) with sharp and with rounded necks.
#   lmee run jobs/reference-rounded.yaml        (about 5 min on one core)
# The sharp-neck run ends FAILED NEWTON_DIVERGED near λ = 1.67: its path loses stability at one
# neck edge (see checks.stability and the message). The run with fillets of 0.15 R reaches
# λ = 2 on a stable path (ΔΩ/Ω0(2) ≈ 2.92).
name: reference-rounded
description: Reference chain to λ = 2, sharp against rounded necks.
geometry:
  family: linear
  k: 1.7
  n: 4
loading:
  lambda_max: 2.0
  steps: 10
sweep:
  grid:
    mesh.neck_fillet: [0.0, 0.15]
