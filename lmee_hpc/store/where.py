"""A small, safe filter language for ``lmee query --where``.

Grammar (keywords case-insensitive)::

    expr       := or_expr
    or_expr    := and_expr ("or" and_expr)*
    and_expr   := not_expr ("and" not_expr)*
    not_expr   := "not" not_expr | comparison
    comparison := operand [("<" | "<=" | ">" | ">=" | "==" | "=" | "!=" | "<>") operand]
                | "(" expr ")"
    operand    := NUMBER | STRING | NAME | "inf" | "null"
    NAME       := a result/run column (gamma, gauge_factor, state, …), ``params.<key>``, or a bare
                  parameter key (``k``, ``theta``, ``material.mu``) of the jobs in the database
    STRING     := '…' or "…" (no escapes)

The text is tokenised and parsed here, and compiled to SQLAlchemy expressions whose literals are
bound parameters: nothing of the text is ever pasted into SQL. Anything else (``;``, ``--``,
function calls, unknown names, a number compared with a string) is a :class:`WhereError`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Callable

from sqlalchemy import and_, literal, not_, or_

_TOKEN = re.compile(r"""
    (?P<ws>\s+)
  | (?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)
  | (?P<str>'[^']*'|"[^"]*")
  | (?P<op><=|>=|==|!=|<>|<|>|=)
  | (?P<lp>\()
  | (?P<rp>\))
  | (?P<minus>-)
  | (?P<name>[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*)
""", re.VERBOSE)

_KEYWORDS = {"and", "or", "not", "inf", "null", "true", "false"}
MAX_LENGTH = 2000


class WhereError(ValueError):
    """An expression that is not in the grammar (a usage error, exit code 2)."""

    exit_code = 2


@dataclass(frozen=True)
class Tok:
    kind: str
    text: str
    pos: int


@dataclass(frozen=True)
class ColumnRef:
    """What a NAME resolves to: a SQL expression and its kind ('num', 'str', 'bool'), or a
    JSON parameter accessor taking the wanted kind."""

    expr: Any = None
    kind: str = "num"
    json_accessor: Callable[[str], Any] | None = None


def tokenize(text: str) -> list[Tok]:
    if len(text) > MAX_LENGTH:
        raise WhereError(f"--where: expression longer than {MAX_LENGTH} characters")
    out, pos = [], 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if not m:
            raise WhereError(f"--where: unexpected character {text[pos]!r} at position {pos + 1} "
                             f"(allowed: names, numbers, 'strings', < <= > >= == != and or not ( ))")
        kind = m.lastgroup
        if kind != "ws":
            tok = m.group()
            if kind == "name" and tok.lower() in _KEYWORDS:
                kind = tok.lower()
            out.append(Tok(kind, tok, pos))
        pos = m.end()
    out.append(Tok("end", "", len(text)))
    return out


class _Parser:
    def __init__(self, text: str, resolve: Callable[[str], ColumnRef]):
        self.toks = tokenize(text)
        self.i = 0
        self.resolve = resolve

    def peek(self) -> Tok:
        return self.toks[self.i]

    def take(self, kind: str | None = None) -> Tok:
        t = self.toks[self.i]
        if kind is not None and t.kind != kind:
            want = {"rp": "')'", "end": "end of expression"}.get(kind, kind)
            got = t.text or "end of expression"
            raise WhereError(f"--where: expected {want} at position {t.pos + 1}, found {got!r}")
        self.i += 1
        return t

    def parse(self):
        if self.peek().kind == "end":
            raise WhereError("--where: empty expression")
        e = self.or_expr()
        self.take("end")
        return e

    def or_expr(self):
        parts = [self.and_expr()]
        while self.peek().kind == "or":
            self.take()
            parts.append(self.and_expr())
        return parts[0] if len(parts) == 1 else or_(*parts)

    def and_expr(self):
        parts = [self.not_expr()]
        while self.peek().kind == "and":
            self.take()
            parts.append(self.not_expr())
        return parts[0] if len(parts) == 1 else and_(*parts)

    def not_expr(self):
        if self.peek().kind == "not":
            self.take()
            return not_(self.not_expr())
        return self.comparison()

    def comparison(self):
        if self.peek().kind == "lp":
            self.take()
            e = self.or_expr()
            self.take("rp")
            return e
        left = self.operand()
        if self.peek().kind != "op":
            if left[0] == "col" and left[1].kind == "bool":
                return left[1].expr.is_(True)
            raise WhereError(f"--where: expected a comparison operator after "
                             f"{self.toks[self.i - 1].text!r} at position {self.peek().pos + 1}")
        op = self.take().text
        right = self.operand()
        return _compare(left, op, right)

    def operand(self):
        t = self.peek()
        if t.kind == "minus":
            self.take()
            n = self.peek()
            if n.kind == "num":
                self.take()
                return ("lit", -float(n.text), "num")
            if n.kind == "inf":
                self.take()
                return ("lit", -math.inf, "num")
            raise WhereError(f"--where: '-' must precede a number (position {t.pos + 1})")
        if t.kind == "num":
            self.take()
            return ("lit", float(t.text), "num")
        if t.kind == "inf":
            self.take()
            return ("lit", math.inf, "num")
        if t.kind == "null":
            self.take()
            return ("lit", None, "null")
        if t.kind in ("true", "false"):
            self.take()
            return ("lit", t.kind == "true", "bool")
        if t.kind == "str":
            self.take()
            return ("lit", t.text[1:-1], "str")
        if t.kind == "name":
            self.take()
            if self.peek().kind == "lp":
                raise WhereError(f"--where: function calls are not allowed ({t.text}(…))")
            return ("col", self.resolve(t.text), t.text)
        got = t.text or "end of expression"
        raise WhereError(f"--where: expected a name, number or string at position {t.pos + 1}, "
                         f"found {got!r}")


_OPS = {"<": "__lt__", "<=": "__le__", ">": "__gt__", ">=": "__ge__", "==": "__eq__",
        "=": "__eq__", "!=": "__ne__", "<>": "__ne__"}


def _sql(side, kind_wanted: str):
    if side[0] == "lit":
        return literal(side[1])
    ref: ColumnRef = side[1]
    if ref.json_accessor is not None:
        return ref.json_accessor(kind_wanted)
    return ref.expr


def _kind(side) -> str | None:
    if side[0] == "lit":
        return side[2]
    ref: ColumnRef = side[1]
    return None if ref.json_accessor is not None else ref.kind


def _compare(left, op: str, right):
    kl, kr = _kind(left), _kind(right)
    if left[0] == "lit" and right[0] == "lit":
        raise WhereError("--where: a comparison needs at least one column name")
    if "null" in (kl, kr):
        if op not in ("==", "=", "!=", "<>"):
            raise WhereError("--where: null can only be compared with == or !=")
        col = _sql(left if kl != "null" else right, "num")
        return col.is_(None) if op in ("==", "=") else col.is_not(None)
    kind = kl or kr or "num"
    if kl and kr and kl != kr:
        raise WhereError(f"--where: cannot compare {_describe(left)} ({kl}) with "
                         f"{_describe(right)} ({kr})")
    if kind in ("str", "bool") and op not in ("==", "=", "!=", "<>"):
        raise WhereError(f"--where: {op} needs numbers; {kind} values take == or !=")
    a, b = _sql(left, kind), _sql(right, kind)
    return getattr(a, _OPS[op])(b)


def _describe(side) -> str:
    return repr(side[1]) if side[0] == "lit" else side[2]


def compile_where(text: str, resolve: Callable[[str], ColumnRef]):
    """Parse ``text`` and return an SQLAlchemy boolean expression.

    Args:
        text: the user's expression.
        resolve: maps a NAME to a :class:`ColumnRef`; raises :class:`WhereError` for unknown
            names.

    Raises:
        WhereError: the text is not in the grammar.
    """
    return _Parser(text, resolve).parse()
