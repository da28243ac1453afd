#!/usr/bin/env bash
# Install (scripts/setup.sh --test: as root, or as a user with sudo for apt-get), start the test
# services, build the documentation (Sphinx, warnings as errors), run the whole test suite:
# serially, then the MPI-marked physics and network tests again on 2 ranks.
#
#   bash scripts/test.sh                 # everything
#   bash scripts/test.sh tests/physics   # extra arguments go to the serial pytest call
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --test
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 PYTHONDONTWRITEBYTECODE=1
# Services the tests use (PostgreSQL, Slurm) are started by scripts/test-services.sh when this runs
# as root; it prints the environment (LMEE_TEST_PG_URL, ...) to use. Run as a user, those tests
# skip (or use a server given by LMEE_TEST_PG_URL).
if [ -f scripts/test-services.sh ]; then
  eval "$(bash scripts/test-services.sh)"
fi
py=.venv/bin/python
status=0
docs=0
if [ $# = 0 ]; then
  echo "== docs: sphinx-build -W (docs/_build/html) =="
  "$py" -m sphinx -W --keep-going -E -q -b html docs docs/_build/html || docs=1
fi
"$py" -m pytest -q -ra "$@" || status=$?
[ $status = 5 ] && status=0   # "no tests ran" (a filtered call) is not a failure
if [ $status = 0 ] && [ $# = 0 ]; then
  echo "== MPI: physics tests on 2 ranks =="
  mpirun -n 2 --bind-to core "$py" -m pytest -q -m mpi -p no:cacheprovider \
      tests/physics tests/network || status=$?
  [ $status = 5 ] && status=0
fi
[ $docs = 0 ] || { echo "test.sh: the documentation build failed (warnings are errors)" >&2; [ $status != 0 ] || status=1; }
exit $status
