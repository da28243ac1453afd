# Fields for ParaView: sawtooth chains (k = 1.7, four links) at θ = 20° and 60°, stretched to
# λ = 1.5, with the liquid metal and the elastomer stored at λ = 1 and every step (XDMF files
# beside each run's HDF5 file; `lmee export RUN --out DIR` writes them anywhere).
#   lmee run jobs/fields-sawtooth.yaml        (a few minutes on one core)
#   python docs/scripts/field_figures.py      (runs this job, then draws docs/figures/fields/)
# Sharp necks (neck_fillet 0), so that both angles mesh: the rounded rim of the θ = 60° chain's
# first neck would be cut obliquely by the end face. At k = 1.7 (neck radius 0.53 R) the rim
# moves ΔΩ/Ω0 by less than 0.6 %.
name: fields-sawtooth
description: Sawtooth k = 1.7, θ = 20° and 60°, fields at λ = 1 … 1.5 for ParaView.
geometry: {family: sawtooth, k: 1.7, n: 4}
loading: {lambda_max: 1.5, steps: 5}
mesh: {h: 0.3, neck_fillet: 0.0}
outputs: {fields: true}
sweep:
  grid:
    theta: [20.0, 60.0]
