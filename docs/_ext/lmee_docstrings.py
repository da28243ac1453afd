"""Docstrings of the package write maths in plain Unicode: |x| is an absolute value or a norm.
reStructuredText would read ``|x|`` as a substitution reference, so this hook escapes every ``|``
before autodoc parses a docstring, except inside inline literals (````…````), literal blocks
(after ``::``) and grid tables (lines starting with ``|`` or ``+``).
"""

from __future__ import annotations

import re

_LITERAL = re.compile(r"(``.*?``)")


def _escape(text: str) -> str:
    parts = _LITERAL.split(text)
    return "".join(p if p.startswith("``") else p.replace("|", r"\|") for p in parts)


def escape_bars(lines: list[str]) -> list[str]:
    out: list[str] = []
    literal_indent: int | None = None
    expect_literal = False
    for line in lines:
        stripped = line.lstrip()
        indent = len(line) - len(stripped)
        if literal_indent is not None:
            if stripped and indent <= literal_indent:
                literal_indent = None
            else:
                out.append(line)
                continue
        if expect_literal and stripped:
            expect_literal = False
            literal_indent = indent - 1 if indent > 0 else None
            if literal_indent is not None:
                out.append(line)
                continue
        if stripped.startswith(("|", "+")) and stripped.rstrip().endswith(("|", "+")):
            out.append(line)  # a grid table row
        else:
            out.append(_escape(line))
        if stripped.endswith("::"):
            expect_literal = True
            literal_indent = None
    return out


def _process(app, what, name, obj, options, lines):
    lines[:] = escape_bars(lines)


#: Attributes SQLAlchemy's declarative base puts on every model class: its documentation, not ours.
_FOREIGN_ATTRIBUTES = {"metadata", "registry"}


def _skip(app, what, name, obj, skip, options):
    if what == "class" and name in _FOREIGN_ATTRIBUTES:
        return True
    return None


def setup(app):
    app.connect("autodoc-process-docstring", _process)
    app.connect("autodoc-skip-member", _skip)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
