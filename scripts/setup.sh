#!/usr/bin/env bash
# Set up lmee_hpc on Debian 12 (DOLFINx 0.5.2) or Debian 13 (DOLFINx 0.9.0).
#
#   bash scripts/setup.sh              # runtime only
#   bash scripts/setup.sh --postgres   # also the PostgreSQL driver (psycopg)
#   bash scripts/setup.sh --test       # also the test tools (pytest, PostgreSQL driver, Sphinx)
#   bash scripts/setup.sh --bench      # also the peer code of the benchmarks (FElupe; bench/)
#
# Run it as root (no sudo needed) or as a user: a user's call runs only apt-get through sudo, and
# only when Debian packages are missing; everything else (the .venv) belongs to the caller.
#
# 1. Installs Debian's FEniCSx stack (DOLFINx, PETSc with MUMPS and hypre, petsc4py, mpi4py, h5py,
#    gmsh) and an optimised BLAS when /usr/bin/python3 cannot import dolfinx or OpenBLAS is missing.
# 2. Makes .venv with --system-site-packages from /usr/bin/python3, so the venv sees that stack.
# 3. Installs this package (console script `lmee`) with pip, constrained to the system NumPy: the
#    Debian stack is compiled against it, and a newer NumPy from PyPI would break it.
# Idempotent: a second call only re-checks (a few seconds).
set -euo pipefail
cd "$(dirname "$0")/.."
want_test=0
want_bench=0
want_pg=0
for a in "$@"; do
  case $a in
    --test) want_test=1;; --bench) want_bench=1;; --postgres) want_pg=1;;
    *) echo "setup.sh: unknown option $a (--postgres, --test, --bench)" >&2; exit 2;;
  esac
done

apt_pkgs=(python3-dolfinx-real python3-petsc4py-real python3-mpi4py python3-h5py python3-gmsh
          python3-venv python3-pip python3-scipy python3-matplotlib python3-networkx python3-yaml
          libopenblas0-pthread)
missing=()
for p in "${apt_pkgs[@]}"; do dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "ok installed" || missing+=("$p"); done
if ((${#missing[@]})); then
  if [ "$(id -u)" = 0 ]; then
    as_root=(env DEBIAN_FRONTEND=noninteractive)
  elif command -v sudo >/dev/null; then
    as_root=(sudo env DEBIAN_FRONTEND=noninteractive)
  else
    echo "setup.sh: Debian packages are missing and there is no sudo: run as root" \
         "'apt-get update && apt-get install -y --no-install-recommends ${missing[*]}'," \
         "or run this script as root" >&2
    exit 1
  fi
  echo "setup.sh: apt-get install ${missing[*]}"
  if ! { "${as_root[@]}" apt-get update -qq &&
         "${as_root[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null; }
  then
    echo "setup.sh: apt-get failed; as root run 'apt-get update && apt-get install -y" \
         "--no-install-recommends ${missing[*]}', then this script again" >&2
    exit 1
  fi
fi
/usr/bin/python3 -c "import dolfinx" || { echo "setup.sh: dolfinx does not import after install" >&2; exit 1; }

if [ ! -x .venv/bin/python ]; then
  /usr/bin/python3 -m venv --system-site-packages .venv
fi
constraints=.venv/constraints.txt
/usr/bin/python3 - > "$constraints" <<'PY'
import numpy, scipy, h5py, mpi4py, matplotlib
for m in (numpy, scipy, h5py, mpi4py, matplotlib):
    print(f"{m.__name__}=={m.__version__}")
PY
extras=""
[ $want_pg = 1 ] && extras="postgres"
[ $want_test = 1 ] && extras="${extras:+$extras,}test,docs"
[ $want_bench = 1 ] && extras="${extras:+$extras,}bench"
[ -n "$extras" ] && extras="[$extras]"
stamp=.venv/.lmee-installed$extras
if [ ! -e "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  .venv/bin/python -m pip install -q --disable-pip-version-check -c "$constraints" -e ".$extras"
  touch "$stamp"
fi
.venv/bin/python -c "import dolfinx, petsc4py, numpy, lmee_hpc; print('setup.sh: lmee_hpc', lmee_hpc.__version__, 'with DOLFINx', dolfinx.__version__, 'NumPy', numpy.__version__)"
