"""Loading a YAML scenario while remembering where every value came from.

PyYAML's composer gives each node a start and end mark; we keep a map from the
path of every value (``("agents", 0, "task")``) to its :class:`Span`, and for string
values a :class:`TextOrigin` that maps a character offset inside the string back to a
file line and column, so that a syntax error inside an STL formula gets a caret under
the exact character in the YAML file.

A scenario is plain data (:class:`PlainLoader`): UTF-8 text without control characters,
no explicit tags, no timestamps or merge keys, scalar keys only, each key once per
mapping, aliases neither recursive nor expanding past :data:`MAX_ALIAS_EXPANSION` values,
nesting at most :data:`MAX_YAML_DEPTH` deep. Each violation is one located diagnostic.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import Any

import yaml

from ..diagnostics import Span, StlagcError, error

PathKey = tuple[Any, ...]


@dataclasses.dataclass(frozen=True, slots=True)
class TextOrigin:
    """Where a string value sits in its file.

    ``lines`` holds, for every line of the string's text, the (1-based) file line and
    column of its first character. Offsets past the end of a line map to the end of it.
    """

    file: str
    lines: tuple[tuple[int, int], ...]
    text: str
    #: Where every character (and the end) sits, for text YAML folded or re-indented
    #: (block scalars): ``points[k]`` is the (line, column) of ``text[k]``. None: use ``lines``.
    points: tuple[tuple[int, int], ...] | None = None

    @staticmethod
    def synthetic(text: str, file: str = "<string>") -> TextOrigin:
        """An origin for text that is not in a file (``--set``, tests): line 1, column 1."""
        return TextOrigin(file, tuple((k + 1, 1) for k in range(max(1, text.count("\n") + 1))), text)

    def position(self, offset: int) -> tuple[int, int]:
        offset = max(0, min(offset, len(self.text)))
        if self.points is not None:
            return self.points[offset]
        k = self.text.count("\n", 0, offset)
        line_start = self.text.rfind("\n", 0, offset) + 1
        k = min(k, len(self.lines) - 1)
        line, column = self.lines[k]
        return line, column + (offset - line_start)

    def span(self, start: int, end: int | None = None) -> Span:
        line, column = self.position(start)
        if end is None or end <= start:
            return Span(self.file, line, column, line, column + 1)
        end_line, end_column = self.position(end)
        return Span(self.file, line, column, end_line, end_column)

    def sub(self, start: int, end: int) -> TextOrigin:
        """The origin of ``text[start:end]`` (for parsing a piece of a value on its own)."""
        piece = self.text[start:end]
        if self.points is not None:
            start, end = max(0, min(start, len(self.text))), max(0, min(end, len(self.text)))
            return TextOrigin(self.file, (self.points[start],), piece, self.points[start:end + 1])
        first = self.position(start)
        rest = [self.lines[min(k, len(self.lines) - 1)]
                for k in range(self.text.count("\n", 0, start) + 1, self.text.count("\n", 0, end) + 1)]
        return TextOrigin(self.file, (first, *rest), piece)

    @property
    def whole(self) -> Span:
        return self.span(0, len(self.text))


@dataclasses.dataclass
class Document:
    """A parsed YAML file: plain Python data plus spans and text origins by path."""

    file: str
    text: str
    data: Any
    spans: dict[PathKey, Span]
    origins: dict[PathKey, TextOrigin]

    def span_of(self, path: PathKey) -> Span:
        """The span of the value at ``path``, or of its nearest ancestor that has one."""
        path = tuple(path)
        while path:
            if path in self.spans:
                return self.spans[path]
            path = path[:-1]
        return self.spans.get((), Span(self.file, 1, 1, 1, 2))

    def key_span(self, path: PathKey) -> Span:
        """The span of the mapping key that introduces ``path`` (for 'unknown key' errors)."""
        return self.spans.get(("<key>",) + tuple(path), self.span_of(path))

    def origin_of(self, path: PathKey) -> TextOrigin:
        path = tuple(path)
        if path in self.origins:
            return self.origins[path]
        span = self.span_of(path)
        value = self.get(path)
        text = value if isinstance(value, str) else str(value)
        return TextOrigin(self.file, ((span.line, span.column),), text)

    def get(self, path: PathKey) -> Any:
        node = self.data
        for key in path:
            node = node[key]
        return node


# ----------------------------------------------------------------------------- plain-data loader
#: Deepest nesting of YAML collections a scenario may use (the shipped specs use 5); deeper input
#: would exhaust Python's recursion in the composer, so it is refused with its location.
MAX_YAML_DEPTH = 64
#: Most nodes that aliases may expand to, in all (a "billion laughs" document expands to 10^9).
MAX_ALIAS_EXPANSION = 100_000
#: Characters YAML forbids in a stream (PyYAML reports them at 1:1, with a newline in the text).
_NON_PRINTABLE = re.compile("[^\x09\x0A\x0D\x20-\x7E\x85\xA0-\uD7FF\uE000-\uFFFD\U00010000-\U0010ffff]")


def _plain_resolvers() -> dict:
    """SafeLoader's implicit resolvers minus timestamps, ``=`` and merge keys (``<<``):
    a scenario is numbers, strings, booleans, nulls, lists and mappings, nothing else."""
    dropped = {"tag:yaml.org,2002:timestamp", "tag:yaml.org,2002:value", "tag:yaml.org,2002:merge"}
    return {first: [(tag, rx) for tag, rx in items if tag not in dropped]
            for first, items in yaml.SafeLoader.yaml_implicit_resolvers.items()}


class PlainDataError(Exception):
    """A YAML construct beyond plain data, raised at ``mark`` (converted to a diagnostic)."""

    def __init__(self, code: str, message: str, mark, hint: str | None = None):
        super().__init__(message)
        self.code, self.message, self.mark, self.hint = code, message, mark, hint


class PlainLoader(yaml.SafeLoader):
    """A SafeLoader that composes only plain data: no explicit tags (``!!python/...``,
    ``!include``, ``!!int "one"``), no recursive aliases, bounded alias expansion and
    nesting depth. Keys are checked when the nodes are turned into Python values."""

    yaml_implicit_resolvers = _plain_resolvers()

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._open_anchors: set[str] = set()
        self._sizes: dict[int, int] = {}  # id(node) -> number of nodes it expands to
        self._expanded = 0

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            node = self.anchors.get(event.anchor)
            if event.anchor in self._open_anchors:
                raise PlainDataError("yaml-alias", f"alias '*{event.anchor}' refers to the value that contains it "
                                     "(a recursive structure)", event.start_mark,
                                     hint="a scenario is a tree of plain data; copy the value instead")
            if node is not None:
                self._expanded += self._sizes.get(id(node), 1)
                if self._expanded > MAX_ALIAS_EXPANSION:
                    raise PlainDataError("yaml-alias", f"aliases expand to more than {MAX_ALIAS_EXPANSION:,} values",
                                         event.start_mark, hint="a scenario this large needs no aliases: use "
                                         "an indexed family ('ids: 1..N') and 'for:' selectors")
            return super().compose_node(parent, index)
        tag = getattr(event, "tag", None)
        if tag is not None:
            shown = "!!" + tag[len("tag:yaml.org,2002:"):] if tag.startswith("tag:yaml.org,2002:") else tag
            raise PlainDataError("yaml-tag", f"YAML tag '{shown}' is not allowed: a scenario is plain data",
                                 event.start_mark, hint="remove the tag; numbers, strings, true/false, lists and "
                                 "mappings need none")
        anchor = getattr(event, "anchor", None)
        self._depth += 1
        if self._depth > MAX_YAML_DEPTH:
            raise PlainDataError("yaml-depth", f"the YAML nests deeper than {MAX_YAML_DEPTH} levels",
                                 event.start_mark, hint="a scenario needs a few levels; check the brackets")
        if anchor is not None:
            self._open_anchors.add(anchor)
        node = super().compose_node(parent, index)
        self._open_anchors.discard(anchor)
        self._depth -= 1
        children = node.value if isinstance(node, yaml.SequenceNode) else \
            [n for kv in node.value for n in kv] if isinstance(node, yaml.MappingNode) else ()
        self._sizes[id(node)] = 1 + sum(self._sizes.get(id(c), 1) for c in children)
        return node


def _mark_span(file: str, node: yaml.Node) -> Span:
    s, e = node.start_mark, node.end_mark
    return Span(file, s.line + 1, s.column + 1, e.line + 1, e.column + 1)


def _block_points(raw_lines: list[str], first_line: int, value: str) -> tuple[tuple[int, int], ...] | None:
    """The file position of every character of a block scalar's value (``|`` or ``>``).

    Folding turns a line break into a space and both styles drop the block's indentation,
    so the value's characters are matched, in order, with the file's non-blank characters
    from ``first_line`` (0-based) on; whitespace in the value sits just after the character
    before it. None if the two do not match (then the per-line approximation is used).
    """
    points: list[tuple[int, int]] = []
    line, col = first_line, 0
    last = (first_line + 1, 1)
    for ch in value:
        if ch.isspace():
            points.append((last[0], last[1] + 1) if points else last)
            continue
        while line < len(raw_lines) and (col >= len(raw_lines[line]) or raw_lines[line][col].isspace()):
            col += 1
            if col >= len(raw_lines[line]):
                line, col = line + 1, 0
        if line >= len(raw_lines) or raw_lines[line][col] != ch:
            return None
        last = (line + 1, col + 1)
        points.append(last)
        col += 1
    points.append((last[0], last[1] + 1))
    return tuple(points)


def _scalar_origin(file: str, raw_lines: list[str], node: yaml.ScalarNode) -> TextOrigin:
    """Map a string scalar's characters to file positions (best effort for folded styles)."""
    value: str = node.value
    s = node.start_mark
    style = node.style
    if style in ("|", ">"):
        points = _block_points(raw_lines, s.line + 1, value)
        if points is not None:
            return TextOrigin(file, (points[0],), value, points)
        # Block scalar: content starts on the next line, at its indentation.
        out: list[tuple[int, int]] = []
        file_line = s.line + 1  # 0-based index of the first content line
        for _ in value.split("\n"):
            while file_line < len(raw_lines) and raw_lines[file_line].strip() == "":
                file_line += 1
            if file_line < len(raw_lines):
                raw = raw_lines[file_line]
                indent = len(raw) - len(raw.lstrip(" "))
                out.append((file_line + 1, indent + 1))
            else:
                out.append((file_line + 1, 1))
            file_line += 1
        return TextOrigin(file, tuple(out), value)
    first_col = s.column + 1 + (1 if style in ("'", '"') else 0)
    lines = value.split("\n")
    out = [(s.line + 1, first_col)]
    # Multi-line plain/quoted scalars are folded by YAML; approximate continuation lines.
    for k in range(1, len(lines)):
        file_line = s.line + k
        raw = raw_lines[file_line] if file_line < len(raw_lines) else ""
        out.append((file_line + 1, len(raw) - len(raw.lstrip(" ")) + 1))
    return TextOrigin(file, tuple(out), value)


def _decode(file: str, raw: bytes) -> str:
    """UTF-8 text of the file; anything else is a located ``[invalid-encoding]`` error (exit 1)."""
    if raw[:2] in (b"\xff\xfe", b"\xfe\xff") or raw[:4] in (b"\x00\x00\xfe\xff", b"\xff\xfe\x00\x00"):
        raise StlagcError(error("invalid-encoding", "the file is UTF-16 or UTF-32 (it starts with a byte-order "
                                "mark); scenarios are UTF-8", Span.point(file, 1, 1),
                                hint="save the file as UTF-8"))
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        good = raw[:exc.start].decode("utf-8-sig", errors="replace")
        line = good.count("\n") + 1
        column = len(good) - (good.rfind("\n") + 1) + 1
        raise StlagcError(error("invalid-encoding", f"byte 0x{raw[exc.start]:02x} is not valid UTF-8 "
                                f"({exc.reason})", Span.point(file, line, column),
                                hint="save the file as UTF-8")) from None


def _check_characters(file: str, text: str) -> None:
    """Control characters (NUL, ...) are refused where they are, before YAML sees them."""
    m = _NON_PRINTABLE.search(text)
    if m is None:
        return
    line = text.count("\n", 0, m.start()) + 1
    column = m.start() - (text.rfind("\n", 0, m.start()) + 1) + 1
    raise StlagcError(error("yaml-syntax", f"control character U+{ord(m.group()):04X} is not allowed in a "
                            "YAML file", Span.point(file, line, column),
                            hint="delete it; write tabs as spaces and other characters as text"))


def _runaway_quote(text: str, problem: yaml.Mark) -> yaml.ScalarToken | None:
    """The quoted string that swallowed the lines up to ``problem``, if there is one.

    A quote left open runs on, over line breaks, to the next quote of its kind, usually the
    opening quote of a later string; YAML then gives up right after it, on the line where
    that string "ended". So: the last quoted scalar that spans several lines and ends on the
    problem's line, just before the problem."""
    found = None
    try:
        for token in yaml.scan(text, Loader=yaml.SafeLoader):
            start, end = token.start_mark, token.end_mark
            if (start.line, start.column) >= (problem.line, problem.column):
                break
            if isinstance(token, yaml.ScalarToken) and token.style in ("'", '"') and end.line > start.line \
                    and end.line == problem.line:
                found = token
    except yaml.YAMLError:
        pass
    return found


def _yaml_error(file: str, exc: yaml.MarkedYAMLError, text: str = "") -> StlagcError:
    runaway = _runaway_quote(text, exc.problem_mark) if exc.problem_mark is not None and text else None
    if runaway is not None:
        s, e = runaway.start_mark, runaway.end_mark
        quote = runaway.style
        return StlagcError(error("yaml-syntax", f"invalid YAML: this quoted string is never closed: it runs on to "
                                 f"line {e.line + 1}, where the {quote} that opens a later string closes it",
                                 Span.point(file, s.line + 1, s.column + 1),
                                 hint=f"add the closing {quote} on line {s.line + 1} " + (
                                     "(inside \"...\" write a quote as \\\")" if quote == '"' else
                                     "(inside '...' write a quote as '')")))
    mark = exc.problem_mark or exc.context_mark
    line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
    problem = " ".join((exc.problem or str(exc)).split())  # one line: '[code]' stays on the first
    ctx = f" ({exc.context})" if exc.context else ""
    hint = "check indentation and that every 'key: value' pair has a space after the colon"
    cm = exc.context_mark
    if exc.context == "while scanning a quoted scalar" and cm is not None:
        # The end of the file is where the scanner noticed; the quote that is never closed is the mistake.
        return StlagcError(error("yaml-syntax", "invalid YAML: this quoted string is never closed "
                                 f"({problem} at line {line})", Span.point(file, cm.line + 1, cm.column + 1),
                                 hint="add the closing quote (inside \"...\" write a quote as \\\")"))
    if exc.context and cm is not None and exc.problem_mark is not None and \
            (cm.line, cm.column) != (exc.problem_mark.line, exc.problem_mark.column):
        words = [w for w in exc.context.split() if w not in ("while", "parsing", "scanning")]
        if words and words[0] in ("a", "an", "the"):
            words = words[1:]
        hint = f"the {' '.join(words)} started at line {cm.line + 1}, column {cm.column + 1}; " + hint
    return StlagcError(error("yaml-syntax", f"invalid YAML: {problem}{ctx}", Span.point(file, line, col), hint=hint))


def _compose(file: str, text: str) -> yaml.Node | None:
    loader = PlainLoader(text)
    try:
        return loader.get_single_node()
    except PlainDataError as exc:
        raise StlagcError(error(exc.code, exc.message, Span.point(file, exc.mark.line + 1, exc.mark.column + 1),
                                hint=exc.hint)) from None
    except yaml.MarkedYAMLError as exc:
        raise _yaml_error(file, exc, text) from None
    except yaml.YAMLError as exc:
        raise StlagcError(error("yaml-syntax", "invalid YAML: " + " ".join(str(exc).split()),
                                Span.point(file, 1, 1))) from None
    finally:
        loader.dispose()


def _scalar_value(file: str, node: yaml.ScalarNode) -> Any:
    """The Python value of a plain, implicitly typed scalar (the loader refused explicit tags)."""
    try:
        return PlainLoader("").construct_object(node, deep=True)
    except (yaml.YAMLError, ValueError, TypeError, AttributeError, OverflowError) as exc:
        s = node.start_mark  # pragma: no cover - implicit resolution yields only constructible scalars
        raise StlagcError(error("yaml-syntax", f"invalid YAML value {node.value!r}: {exc}",
                                Span.point(file, s.line + 1, s.column + 1))) from None


def load_document(path: str | Path, text: str | None = None) -> Document:
    """Read and compose a YAML file of plain data; broken YAML raises :class:`StlagcError`.

    Codes: ``[yaml-syntax]`` (broken YAML, control characters), ``[invalid-encoding]`` (not
    UTF-8), ``[yaml-tag]``, ``[yaml-alias]``, ``[yaml-depth]``, ``[yaml-key]`` (a mapping or
    list as a key) and ``[duplicate-key]`` (at the second occurrence).
    """
    file = str(path)
    if text is None:
        try:
            raw = Path(path).read_bytes()
        except FileNotFoundError:
            raise StlagcError(error("file-not-found", "no such file or directory", Span(file, 0, 0, 0, 0),
                                    hint="check the path; it is relative to the current directory")) from None
        except IsADirectoryError:
            raise StlagcError(error("file-unreadable", "is a directory, not a scenario file",
                                    Span(file, 0, 0, 0, 0))) from None
        except OSError as exc:
            raise StlagcError(error("file-unreadable", f"cannot read the file: {exc}",
                                    Span(file, 0, 0, 0, 0))) from None
        text = _decode(file, raw)
    _check_characters(file, text)
    root = _compose(file, text)
    raw_lines = text.splitlines()
    spans: dict[PathKey, Span] = {}
    origins: dict[PathKey, TextOrigin] = {}

    def build(node: yaml.Node, path: PathKey) -> Any:
        spans[path] = _mark_span(file, node)
        if isinstance(node, yaml.MappingNode):
            out: dict[Any, Any] = {}
            first: dict[Any, yaml.Node] = {}
            for key_node, value_node in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    kind = "mapping" if isinstance(key_node, yaml.MappingNode) else "list"
                    raise StlagcError(error("yaml-key", f"a key must be a name or a number, not a {kind}",
                                            _mark_span(file, key_node),
                                            hint="write 'name: value'; '? ' introduces a complex key"))
                key = _scalar_value(file, key_node)
                if key in first:
                    s = first[key].start_mark
                    raise StlagcError(error("duplicate-key", f"duplicate key '{key}' (first at line {s.line + 1}, "
                                            f"column {s.column + 1})", _mark_span(file, key_node),
                                            hint="a key may appear once per mapping; merge the two entries"))
                first[key] = key_node
                spans[("<key>",) + path + (key,)] = _mark_span(file, key_node)
                out[key] = build(value_node, path + (key,))
            return out
        if isinstance(node, yaml.SequenceNode):
            return [build(item, path + (k,)) for k, item in enumerate(node.value)]
        value = _scalar_value(file, node)
        if isinstance(value, str):
            origins[path] = _scalar_origin(file, raw_lines, node)
        return value

    data = build(root, ()) if root is not None else {}
    return Document(file, text, data, spans, origins)
