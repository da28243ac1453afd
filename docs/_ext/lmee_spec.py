"""Sphinx directive ``lmee-spec``: tables of every job-spec field, generated from the Pydantic
models of :mod:`lmee_hpc.spec` (name, type, default, constraints, description), so the page is
the code's own account of the spec and cannot drift from it.

    ```{lmee-spec} lmee_hpc.spec.scene.MeshOptions
    ```

The argument is a model's import path; the output is a MyST table parsed in place. Nested models
and discriminated unions show as their class names (document those with their own directive).
"""

from __future__ import annotations

import importlib
import typing

from docutils import nodes
from docutils.statemachine import StringList
from pydantic_core import PydanticUndefined
from sphinx.util.docutils import SphinxDirective

_CONSTRAINTS = {"gt": ">", "ge": "≥", "lt": "<", "le": "≤", "min_length": "length ≥",
                "max_length": "length ≤", "pattern": "pattern"}


def _type(annotation) -> str:
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Annotated:
        return _type(args[0])
    if origin is typing.Literal:
        return " \\| ".join(f"`{a!r}`".replace("'", '"') for a in args)
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", typing.Union)):
        return " \\| ".join(_type(a) for a in args)
    if origin in (list, tuple, dict):
        inner = ", ".join(_type(a) for a in args if a is not Ellipsis)
        return f"{origin.__name__}[{inner}]"
    if annotation is type(None):
        return "null"
    return getattr(annotation, "__name__", str(annotation))


def _constraints(info) -> str:
    out = []
    for m in info.metadata:
        for attr, sym in _CONSTRAINTS.items():
            v = getattr(m, attr, None)
            if v is not None:
                out.append(f"{sym} {v}")
    return ", ".join(out)


def _default(info) -> str:
    if info.is_required():
        return "required"
    if info.default_factory is not None:
        try:
            v = info.default_factory()
        except TypeError:
            return ""
    else:
        v = info.default
    if v is PydanticUndefined:
        return ""
    if hasattr(v, "model_dump"):
        return f"{type(v).__name__}()" if not v.model_dump() else f"`{v.model_dump()}`"
    return f"`{v!r}`".replace("'", '"') if v is not None else "`null`"


def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def model_table(model) -> str:
    """A MyST table of ``model``'s fields."""
    lines = ["| field | type | default | constraints | description |", "|---|---|---|---|---|"]
    for name, info in model.model_fields.items():
        lines.append(f"| `{name}` | {_type(info.annotation)} | {_default(info)} | "
                     f"{_cell(_constraints(info))} | {_cell(info.description or '')} |")
    return "\n".join(lines)


class LmeeSpec(SphinxDirective):
    """``{lmee-spec} module.Model``: the field table of one spec model."""

    required_arguments = 1
    has_content = False

    def run(self):
        module, _, name = self.arguments[0].rpartition(".")
        model = getattr(importlib.import_module(module), name)
        doc = (model.__doc__ or "").strip()
        text = (doc + "\n\n" if doc else "") + model_table(model)
        container = nodes.container()
        self.state.nested_parse(StringList(text.splitlines(), source=self.arguments[0]),
                                self.content_offset, container)
        return container.children


def setup(app):
    app.add_directive("lmee-spec", LmeeSpec)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
