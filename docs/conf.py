"""Sphinx configuration of the lmee_hpc documentation (MyST Markdown pages, autodoc API).

Build: ``.venv/bin/python -m sphinx -W -b html docs docs/_build/html`` (``scripts/test.sh`` runs it
with warnings as errors). The API pages import the package with the FEniCSx stack mocked, so the
build does not need DOLFINx and does not depend on its version.
"""

from __future__ import annotations

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))
sys.path.insert(0, str(DOCS.parent))

import lmee_hpc  # noqa: E402

project = "lmee_hpc"
author = "the lmee_hpc authors"
release = version = lmee_hpc.__version__
copyright = "the lmee_hpc authors"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "lmee_cli",            # docs/_ext/lmee_cli.py: the CLI reference, generated from the Typer app
    "lmee_docstrings",     # docs/_ext/lmee_docstrings.py: |x| in docstrings is maths, not rST
    "lmee_spec",           # docs/_ext/lmee_spec.py: job-spec field tables from the Pydantic models
]

source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "README.md"]
templates_path: list[str] = []

# MyST: $…$ and $$…$$ maths, ::: fences, definition lists; anchors for ## and ### headings so that
# pages can link to sections ([text](page.md#anchor)).
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist", "attrs_inline"]
myst_heading_anchors = 3
myst_dmath_double_inline = True

# The FEniCSx stack and gmsh are mocked for autodoc: the API pages render from docstrings without
# DOLFINx, on any Debian release (or none).
autodoc_mock_imports = ["dolfinx", "petsc4py", "mpi4py", "ufl", "basix", "ffcx", "gmsh"]
# ignore-module-all: document what each module defines, not names it re-exports in __all__.
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False,
                           "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_class_signature = "separated"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
napoleon_use_ivar = True      # "Attributes:" as fields: no second entry beside autodoc's own
autodoc_inherit_docstrings = False  # third-party base classes (SQLAlchemy types) keep their docs

html_theme = "furo"
html_title = f"lmee_hpc {release}"
html_static_path: list[str] = []
pygments_style = "sphinx"
smartquotes = False  # keep `--job` and quotes as typed

# Pages pulled in from the repository root (bench/RESULTS.md, CHANGELOG.md) start at heading
# levels other engineers choose; their headings are theirs, not a build error.
suppress_warnings = ["myst.header", "toc.empty_glob"]  # "More topics" may be empty
