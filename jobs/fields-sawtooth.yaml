# Fields for ParaView: sawtooth chains (k = 1.7, four links) at θ = 20° and 60°, stretched to
# λ = 1.5, with the liquid metal and the elastomer stored at λ = 1 and every step (XDMF files
# beside each run's HDF5 file; `lmee export RUN --out DIR` writes them anywhere).
#   lmee run jobs/fields-sawtooth.yaml        (a few minutes on one core)
#   python docs/scripts/field_figures.py      (runs this job, then draws docs/figures/fields/)
# Necks rounded with the default rim (ρ = 0.15 R), as in every scene.
name: fields-sawtooth
description: Sawtooth k = 1.7, θ = 20° and 60°, fields at λ = 1 … 1.5 for ParaView.
geometry: {family: sawtooth, k: 1.7, n: 4}
loading: {lambda_max: 1.5, steps: 5}
mesh: {h: 0.3}
outputs: {fields: true}
sweep:
  grid:
    theta: [20.0, 60.0]
