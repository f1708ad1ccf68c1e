"""Algebraic names of reduced places, and their parser: a name records the reductions that made a place.

Grammar (whitespace ignored)::

    name  := leaf | rule "(" name ("," name)* ")"
    rule  := seq | par | alt | arr | wdr | xfer | block
    leaf  := bare | quoted         bare `x` stands for place id `p:x`; 'x' (quotes doubled inside) for id `x`

`seq` sequential activities, `par` parallel activities, `alt` choice, `arr` arrival of agents into a
team's activity, `wdr` withdrawal, `xfer` agent transfer, `block` an irreducible part.

>>> format_name(Op(rule="seq", children=(Leaf(id="p:scout"), Leaf(id="p:stereo"))))
'seq(scout,stereo)'
>>> parse_name("par(a, seq(b,c))") == Op(rule="par", children=(Leaf(id="p:a"), Op(rule="seq", children=(Leaf(id="p:b"), Leaf(id="p:c")))))
True
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal, NoReturn

from missions.errors import NetError
from missions.net import ids

Rule = Literal["seq", "par", "alt", "arr", "wdr", "xfer", "block"]
RULES: tuple[str, ...] = ("seq", "par", "alt", "arr", "wdr", "xfer", "block")
_BARE = re.compile(r"[A-Za-z0-9_:.@\-+>→]+")


@dataclass(frozen=True, kw_only=True)
class Leaf:
    id: str  # an original place of the plan net


@dataclass(frozen=True, kw_only=True)
class Op:
    rule: Rule
    children: tuple[Leaf | Op, ...]


Name = Leaf | Op


class PlaceNameError(NetError):
    """A reduced place name that does not parse."""

    title = "bad place name"


def format_name(expr: Name) -> str:
    """The canonical text of a name."""
    if isinstance(expr, Leaf):
        return _leaf_text(expr.id)
    return f"{expr.rule}({','.join(format_name(c) for c in expr.children)})"


def _leaf_text(pid: str) -> str:
    if ids.is_place(pid):
        bare = ids.label(pid)
        if bare and _BARE.fullmatch(bare):
            return bare
    return "'" + pid.replace("'", "''") + "'"


def parse_name(text: str) -> Name:
    """Parse a name back into the structure it stands for; raises PlaceNameError on bad text."""
    p = _Parser(text)
    expr = p.expr()
    p.skip()
    if p.i != len(text):
        p.fail("unexpected text after the name")
    return expr


def leaves(expr: Name) -> tuple[str, ...]:
    """The original place ids a name covers, left to right."""
    if isinstance(expr, Leaf):
        return (expr.id,)
    return tuple(x for c in expr.children for x in leaves(c))


class _Parser:
    def __init__(self, text: str) -> None:
        self.text, self.i = text, 0

    def fail(self, why: str) -> NoReturn:
        raise PlaceNameError(f"{why} at position {self.i} in {self.text!r}")

    def skip(self) -> None:
        while self.i < len(self.text) and self.text[self.i].isspace():
            self.i += 1

    def expr(self) -> Name:
        self.skip()
        if self.i >= len(self.text):
            self.fail("a name was expected")
        if self.text[self.i] == "'":
            return Leaf(id=self.quoted())
        m = _BARE.match(self.text, self.i)
        if not m:
            self.fail("a place or a rule was expected")
        word = m.group(0)
        self.i = m.end()
        self.skip()
        if self.i < len(self.text) and self.text[self.i] == "(":
            if word not in RULES:
                self.fail(f"unknown rule {word!r} (known: {', '.join(RULES)})")
            self.i += 1
            children = [self.expr()]
            self.skip()
            while self.i < len(self.text) and self.text[self.i] == ",":
                self.i += 1
                children.append(self.expr())
                self.skip()
            if self.i >= len(self.text) or self.text[self.i] != ")":
                self.fail("')' or ',' was expected")
            self.i += 1
            return Op(rule=word, children=tuple(children))  # type: ignore[arg-type]
        return Leaf(id=ids.place(word))

    def quoted(self) -> str:
        self.i += 1
        out = []
        while True:
            if self.i >= len(self.text):
                self.fail("unterminated quote")
            ch = self.text[self.i]
            if ch == "'":
                if self.text[self.i + 1 : self.i + 2] == "'":
                    out.append("'")
                    self.i += 2
                    continue
                self.i += 1
                return "".join(out)
            out.append(ch)
            self.i += 1
