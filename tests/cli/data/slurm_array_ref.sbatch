#!/bin/bash
# lmee_hpc: a Slurm job array of 4 independent single-node workers for lmee job
# sweep. Each array task is one worker of 2 rank(s) that claims runs from the
# shared queue until none is left (--idle-exit).
#
# Written by `lmee slurm submit` from the template array.sbatch.tmpl (lmee_hpc/cli/templates/,
# also scripts/slurm/; `--dry-run` shows it); edit it and submit it by hand with `sbatch FILE` if
# you like. (In the .tmpl file, $name is a placeholder of Python's string.Template and $$ a
# literal $.)
#
# Stopping: --signal=TERM@120 has Slurm send SIGTERM to the job step (the workers, not this
# shell) 120 s before the time limit; scancel and pre-emption send SIGTERM too, then SIGKILL
# after KillWait seconds. The worker handles SIGTERM: its current run goes back to the queue at
# once (attempt not counted) and it exits with 143. After SIGKILL the run is requeued by the next
# idle worker or `lmee status` (they see this Slurm job has ended), or when its lease expires.
#SBATCH --job-name=lmee-sweep
#SBATCH --array=0-3
#SBATCH --nodes=1
#SBATCH --ntasks=2
#SBATCH --cpus-per-task=1
#SBATCH --time=02:00:00
#SBATCH --signal=TERM@120
#SBATCH --output=/scratch/lmee-results/slurm/sweep/%x-%A_%a.out
#SBATCH --partition=compute
#SBATCH --account=proj42
set -euo pipefail

# One BLAS/OpenMP thread per rank: extra threads only compete with the other ranks.
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
# Form-compilation cache (FFCx/DOLFINx JIT under $XDG_CACHE_HOME/fenics) on a shared path,
# so forms are compiled once and not again by every node.
export XDG_CACHE_HOME=/scratch/lmee-results/cache
# Database: $LMEE_DB from the submitting environment (sbatch exports it; keep a password in
# ~/.pgpass, not here), else this password-less URL.
export LMEE_DB="${LMEE_DB:-postgresql+psycopg://lmee@dbhost/lmee}"
export LMEE_RESULTS=/scratch/lmee-results
mkdir -p "$XDG_CACHE_HOME"

cd /home/u/lmee
# srun starts the MPI ranks; if your site's default MPI plugin is none, add --mpi=pmix (Open MPI).
srun --ntasks=2 /home/u/lmee/.venv/bin/lmee worker --ranks-per-run 2 --idle-exit --lease 120 --job 0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef
