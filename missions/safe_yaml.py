"""Bounded YAML reading for mission files: plain data and the line of every key path, or a Problem.

PyYAML's composer and our old node walk were recursive (50,000 nested `[` raised RecursionError,
and libyaml's Cython composer could overflow the C stack instead), and they expanded aliases
without limit (an anchor bomb grew to 3.8 GB). This builds the data straight from the parser's
event stream, which neither libyaml nor PyYAML's parser produce recursively, with an explicit
stack: nesting, the number of values and what aliases add are counted as they come and refused past
`Limits` with the line. Values are those of `yaml.SafeLoader` (YAML 1.1): plain scalars are
resolved and constructed by the same resolver and constructors; only the two commonest forms
(a decimal integer, a decimal with a fraction) take a shortcut that gives the same value.

Aliases are kept, bounded: an operator may reuse a recipe with `&ir` / `*ir`, and the values an
alias adds are few in a real file. A bound on what aliases add in total (not on their number) stops
every "billion laughs" shape, nested or flat, before it is built: an alias adds the anchored
value's full size, which already counts the aliases inside it. Merge keys (`<<:`) are refused:
they are the one YAML 1.1 feature that changes the meaning of a mapping's keys, and a mission file
written out is clearer.
"""

from __future__ import annotations

import re
from types import GeneratorType
from typing import Any, NoReturn

import yaml

from missions.errors import Problem
from missions.limits import LIMITS, Limits

# libyaml when PyYAML was built with it (the common case): the same events and marks, ~10x faster
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_PLAIN_INT = re.compile(r"-?(?:0|[1-9][0-9]{0,17})\Z")  # YAML 1.1 reads these as int(text); not 010 (octal)
_PLAIN_FLOAT = re.compile(r"-?[0-9]+\.[0-9]+\Z")  # and these as float(text)
_STANDARD_COLLECTIONS = {None, "!", "tag:yaml.org,2002:map", "tag:yaml.org,2002:seq"}
_MERGE = "tag:yaml.org,2002:merge"
# what PyYAML's reader refuses (yaml.reader.Reader.NON_PRINTABLE), found first to name line and column
_NON_PRINTABLE = re.compile("[^\x09\x0a\x0d\x20-\x7e\x85\xa0-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")
_NO_KEY = object()


class YamlProblem(Exception):
    """The file cannot be read as mission YAML; `problem` says where and why."""

    def __init__(self, problem: Problem) -> None:
        super().__init__(problem.message)
        self.problem = problem


def _parent(path: str) -> str:
    """The key path one level up: `a.b[2]` -> `a.b`, `a.b` -> `a`."""
    if path.endswith("]") and "[" in path:
        return path[: path.rindex("[")]
    return path.rsplit(".", 1)[0] if "." in path else ""


def join(path: str, key: Any) -> str:
    if isinstance(key, int) and not isinstance(key, bool):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


class _Frame:
    """An open mapping or list: what is built so far, its key path, its size (values, aliases expanded)."""

    __slots__ = ("anchor", "is_list", "key", "key_line", "line", "obj", "path", "size")

    def __init__(self, obj: Any, path: str, line: int, anchor: str | None) -> None:
        self.obj, self.path, self.line, self.anchor = obj, path, line, anchor
        self.size = 1
        self.key: Any = _NO_KEY  # a mapping's key waiting for its value
        self.key_line = 0
        self.is_list = isinstance(obj, list)


def line_of(lines: dict[str, int], path: str) -> int | None:
    """The line of `path`, else of its nearest parent that has one."""
    probe = path
    while True:
        line = lines.get(probe)
        if line is not None or not probe:
            return line
        probe = _parent(probe)


def decode(data: bytes, limits: Limits = LIMITS) -> str:
    """Mission files are UTF-8 text (a BOM is allowed); anything else is named, with its line."""
    if len(data) > limits.file_bytes:
        raise YamlProblem(
            Problem(
                path="",
                message=f"the file is {len(data):,} bytes; a mission file is at most "
                f"{limits.file_bytes:,} bytes ({limits.file_bytes >> 20} MiB)",
            )
        )
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise YamlProblem(
            Problem(
                path="",
                line=1,
                message="the file is UTF-16 text (it starts with a UTF-16 byte-order mark); save it as UTF-8",
            )
        )
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        hint = " (UTF-16 without a byte-order mark?)" if b"\x00" in data[:4096] else " (a binary file?)"
        raise YamlProblem(
            Problem(
                path="",
                line=line,
                message=f"not UTF-8 text: byte 0x{data[e.start]:02x} at offset {e.start} cannot be decoded{hint}",
            )
        ) from None


def read(text: str, limits: Limits = LIMITS) -> tuple[Any, dict[str, int]]:
    """Plain Python data from YAML text, and the line of each key path (None: an empty document)."""
    if len(text) > limits.file_bytes:  # characters: at least as many bytes
        raise YamlProblem(
            Problem(
                path="",
                message=f"the text is {len(text):,} characters; a mission file is at most {limits.file_bytes:,} bytes",
            )
        )
    bad = _NON_PRINTABLE.search(text)
    if bad is not None:
        line = text.count("\n", 0, bad.start()) + 1
        col = bad.start() - (text.rfind("\n", 0, bad.start()) + 1) + 1
        hint = " (UTF-16 text, or a binary file?)" if bad.group() == "\x00" else ""
        raise YamlProblem(
            Problem(
                path="",
                line=line,
                message=f"control character U+{ord(bad.group()):04X} at "
                f"column {col}; a mission file is plain text{hint}",
            )
        )
    loader = _LOADER(text)
    try:
        return _Builder(loader, limits).build()
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        msg = f"not valid YAML: {e.problem or e.context or e}"
        raise YamlProblem(Problem(path="", line=mark.line + 1 if mark else None, message=msg)) from None
    except yaml.YAMLError as e:  # ReaderError and the like, without a mark
        raise YamlProblem(Problem(path="", message=f"not valid YAML: {e}")) from None
    finally:
        loader.dispose()


class _Builder:
    """Events in, data out (see the module docstring). The loop is written for speed: a 400,000-point
    map is 2 million events, and libyaml alone takes 4 s to hand them over."""

    def __init__(self, loader: Any, limits: Limits) -> None:
        self.loader, self.limits = loader, limits
        self.lines: dict[str, int] = {}
        self.stack: list[_Frame] = []
        self.anchors: dict[str, tuple[Any, int]] = {}  # name -> (value, size)
        self.open_anchors: set[str] = set()
        self.nodes = 0
        self.aliased = 0  # values aliases added
        self.root: Any = _NO_KEY
        self.documents = 0

    def fail(self, line: int | None, message: str, path: str = "") -> NoReturn:
        raise YamlProblem(Problem(path=path, line=line, message=message))

    def build(self) -> tuple[Any, dict[str, int]]:
        get, stack, lines = self.loader.get_event, self.stack, self.lines
        most = self.limits.nodes
        plain_int, plain_float = _PLAIN_INT.match, _PLAIN_FLOAT.match
        while True:
            ev = get()
            cls = type(ev)
            if cls is yaml.ScalarEvent:
                line = ev.start_mark.line + 1
                self.nodes += 1
                if self.nodes > most:
                    self.count(line)
                f = stack[-1] if stack else None
                text = ev.value
                if ev.tag is None and ev.implicit[0] and plain_int(text):
                    value: Any = int(text)
                elif ev.tag is None and ev.implicit[0] and plain_float(text):
                    value = float(text)
                else:
                    as_key = f is not None and not f.is_list and f.key is _NO_KEY
                    where = "" if f is None else f.path if f.is_list or as_key else join(f.path, f.key)
                    value = self.construct(ev, line, as_key, where)
                if ev.anchor is not None:
                    self.anchors[ev.anchor] = (value, 1)
                if f is None:
                    self.root = value
                elif f.is_list:
                    if line != f.line:
                        lines[join(f.path, len(f.obj))] = line
                    f.obj.append(value)
                    f.size += 1
                elif f.key is _NO_KEY:
                    self.set_key(f, value, line)
                else:
                    lines[join(f.path, f.key)] = f.key_line  # a mapping's value is found by its key's line
                    f.obj[f.key] = value
                    f.key = _NO_KEY
                    f.size += 1
            elif cls is yaml.MappingStartEvent or cls is yaml.SequenceStartEvent:
                line = ev.start_mark.line + 1
                self.count(line)
                self.start(ev, line)
            elif cls is yaml.MappingEndEvent or cls is yaml.SequenceEndEvent:
                self.end()
            elif cls is yaml.AliasEvent:
                self.alias(ev, ev.start_mark.line + 1)
            elif cls is yaml.DocumentStartEvent:
                self.documents += 1
                if self.documents > 1:
                    self.fail(ev.start_mark.line + 1, "a second YAML document ('---'); a mission file is one document")
            elif cls is yaml.StreamEndEvent:
                break
        return (None if self.root is _NO_KEY else self.root), self.lines

    def count(self, line: int | None) -> None:
        self.nodes += 1
        if self.nodes > self.limits.nodes:
            self.fail(line, f"more than {self.limits.nodes:,} values in the file (the limit for a mission file)")

    def child_path(self, line: int | None) -> str:
        """The key path of the value about to be added to the open collection, its line recorded."""
        f = self.stack[-1]
        if f.is_list:
            path = join(f.path, len(f.obj))
            if line is not None and line != f.line:
                self.lines[path] = line
            return path
        path = join(f.path, f.key)
        self.lines[path] = f.key_line
        return path

    def add(self, value: Any, size: int, line: int | None, path: str | None = None) -> None:
        """Attach a finished collection or an alias's value to the open collection (or make it the document)."""
        if not self.stack:
            self.root = value
            return
        f = self.stack[-1]
        if f.is_list:
            if path is None:
                self.child_path(line)
            f.obj.append(value)
        elif f.key is _NO_KEY:
            self.set_key(f, value, line)
            return
        else:
            if path is None:
                self.child_path(line)
            f.obj[f.key] = value
            f.key = _NO_KEY
        f.size += size

    def set_key(self, f: _Frame, key: Any, line: int | None) -> None:
        try:
            hash(key)
        except TypeError:
            self.fail(line, "a mapping key must be plain text, not a mapping or a list", f.path)
        if key in f.obj:
            self.fail(line, "key given twice", join(f.path, key))
        f.key, f.key_line = key, line or f.line

    def construct(self, ev: yaml.ScalarEvent, line: int | None, as_key: bool, where: str) -> Any:
        tag, text = ev.tag, ev.value
        if tag is None and ev.implicit[0]:
            if _PLAIN_INT.match(text):
                return int(text)
            if _PLAIN_FLOAT.match(text):
                return float(text)
        if tag is None or tag == "!":
            tag = self.loader.resolve(yaml.ScalarNode, text, ev.implicit)
        if tag == _MERGE and as_key:
            self.fail(line, "merge keys ('<<:') are not supported in a mission file; write the keys out", where)
        # types-PyYAML types an event's marks as either Mark class but a node's as the pure-Python one only
        node = yaml.ScalarNode(tag, text, ev.start_mark, ev.end_mark, ev.style)  # type: ignore[arg-type]
        constructors = self.loader.yaml_constructors
        if tag not in constructors:
            if ev.tag in (None, "!"):  # resolved, not written: YAML 1.1's '<<' and '='
                self.fail(
                    line,
                    f"YAML 1.1 reads {text!r} as a {tag.rsplit(':', 1)[-1]} value, which a mission "
                    f"file cannot hold; quote it to mean the text",
                    where,
                )
            self.fail(
                line,
                f"unknown YAML tag {ev.tag!r} on {text!r}; a mission file holds plain values "
                f"(numbers in metres and seconds, names, true/false)",
                where,
            )
        try:
            value = constructors[tag](self.loader, node)
            if isinstance(value, GeneratorType):  # !!map, !!seq, !!set on a scalar: they refuse it in next()
                made = next(value)
                for _ in value:
                    pass
                value = made
            return value
        except (yaml.constructor.ConstructorError, ValueError, OverflowError, KeyError, TypeError, IndexError) as e:
            # e.g. !!int on text that is no integer, !!timestamp 2024-13-45, !!binary on text
            self.fail(line, f"cannot read {text!r} as {tag.rsplit(':', 1)[-1]}: {e}", where)
        return None  # unreachable: fail raises

    def start(self, ev: yaml.CollectionStartEvent, line: int | None) -> None:
        if ev.tag not in _STANDARD_COLLECTIONS:
            f = self.stack[-1] if self.stack else None
            where = "" if f is None else f.path if f.is_list or f.key is _NO_KEY else join(f.path, f.key)
            self.fail(line, f"unknown YAML tag {ev.tag!r}; a mission file holds plain mappings and lists", where)
        if len(self.stack) >= self.limits.depth:
            self.fail(
                line, f"nested more than {self.limits.depth} levels deep (a mission file needs 7)", self.stack[-1].path
            )
        if self.stack:
            f = self.stack[-1]
            if isinstance(f.obj, dict) and f.key is _NO_KEY:
                self.fail(line, "a mapping key must be plain text, not a mapping or a list", f.path)
            path = self.child_path(line)
        else:
            path = ""
            self.lines[""] = line or 1
        obj: Any = {} if isinstance(ev, yaml.MappingStartEvent) else []
        if ev.anchor is not None:
            self.open_anchors.add(ev.anchor)
        self.stack.append(_Frame(obj=obj, path=path, line=line or 0, anchor=ev.anchor))

    def end(self) -> None:
        f = self.stack.pop()
        if f.anchor is not None:
            self.open_anchors.discard(f.anchor)
            self.anchors[f.anchor] = (f.obj, f.size)
        self.add(f.obj, f.size, f.line, path=f.path)

    def alias(self, ev: yaml.AliasEvent, line: int | None) -> None:
        name = ev.anchor
        where = self.stack[-1].path if self.stack else ""
        if name in self.open_anchors:
            self.fail(line, f"alias *{name} refers to a value that contains it (a loop)", where)
        if name not in self.anchors:
            self.fail(line, f"alias *{name} names no anchor (&{name}) above it", where)
        value, size = self.anchors[name]
        self.aliased += size
        if self.aliased > self.limits.alias_nodes:
            self.fail(
                line,
                f"aliases (*name) add more than {self.limits.alias_nodes:,} values in all (the limit "
                f"for a mission file: an anchor bomb?); write the values out",
                where,
            )
        self.add(value, size, line)
