"""Loading a YAML scenario while remembering where every value came from.

PyYAML's composer gives each node a start and end mark; we keep a map from the
path of every value (``("agents", 0, "task")``) to its :class:`Span`, and for string
values a :class:`TextOrigin` that maps a character offset inside the string back to a
file line and column, so that a syntax error inside an STL formula gets a caret under
the exact character in the YAML file.
"""

from __future__ import annotations

import dataclasses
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

    @staticmethod
    def synthetic(text: str, file: str = "<string>") -> TextOrigin:
        """An origin for text that is not in a file (``--set``, tests): line 1, column 1."""
        return TextOrigin(file, tuple((k + 1, 1) for k in range(max(1, text.count("\n") + 1))), text)

    def position(self, offset: int) -> tuple[int, int]:
        offset = max(0, min(offset, len(self.text)))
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


def _mark_span(file: str, node: yaml.Node) -> Span:
    s, e = node.start_mark, node.end_mark
    return Span(file, s.line + 1, s.column + 1, e.line + 1, e.column + 1)


def _scalar_origin(file: str, raw_lines: list[str], node: yaml.ScalarNode) -> TextOrigin:
    """Map a string scalar's characters to file positions (best effort for folded styles)."""
    value: str = node.value
    s = node.start_mark
    style = node.style
    if style in ("|", ">"):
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


def load_document(path: str | Path, text: str | None = None) -> Document:
    """Read and compose a YAML file; broken YAML raises :class:`StlagcError` ``[yaml-syntax]``."""
    file = str(path)
    if text is None:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except FileNotFoundError:
            raise StlagcError(error("file-not-found", "no such file or directory", Span(file, 0, 0, 0, 0),
                                    hint="check the path; it is relative to the current directory"))
        except IsADirectoryError:
            raise StlagcError(error("file-unreadable", "is a directory, not a scenario file", Span(file, 0, 0, 0, 0)))
        except (OSError, UnicodeDecodeError) as exc:
            raise StlagcError(error("file-unreadable", f"cannot read the file: {exc}", Span(file, 0, 0, 0, 0)))
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        problem = exc.problem or str(exc)
        ctx = f" ({exc.context})" if exc.context else ""
        hint = "check indentation and that every 'key: value' pair has a space after the colon"
        cm = exc.context_mark
        if exc.context and cm is not None and exc.problem_mark is not None and \
                (cm.line, cm.column) != (exc.problem_mark.line, exc.problem_mark.column):
            words = [w for w in exc.context.split() if w not in ("while", "parsing", "scanning")]
            if words and words[0] in ("a", "an", "the"):
                words = words[1:]
            hint = f"the {' '.join(words)} started at line {cm.line + 1}, column {cm.column + 1}; " + hint
        raise StlagcError(error("yaml-syntax", f"invalid YAML: {problem}{ctx}", Span.point(file, line, col),
                                hint=hint))
    except yaml.YAMLError as exc:
        raise StlagcError(error("yaml-syntax", f"invalid YAML: {exc}", Span.point(file, 1, 1)))
    raw_lines = text.splitlines()
    spans: dict[PathKey, Span] = {}
    origins: dict[PathKey, TextOrigin] = {}
    constructor = yaml.SafeLoader("")

    def build(node: yaml.Node, path: PathKey) -> Any:
        spans[path] = _mark_span(file, node)
        if isinstance(node, yaml.MappingNode):
            out: dict[Any, Any] = {}
            for key_node, value_node in node.value:
                key = constructor.construct_object(key_node, deep=True)
                if isinstance(key, list):
                    key = tuple(key)
                spans[("<key>",) + path + (key,)] = _mark_span(file, key_node)
                out[key] = build(value_node, path + (key,))
            return out
        if isinstance(node, yaml.SequenceNode):
            return [build(item, path + (k,)) for k, item in enumerate(node.value)]
        value = constructor.construct_object(node, deep=True)
        if isinstance(value, str):
            origins[path] = _scalar_origin(file, raw_lines, node)
        return value

    data = build(root, ()) if root is not None else {}
    return Document(file, text, data, spans, origins)
