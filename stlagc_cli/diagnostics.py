"""Diagnostics: source spans, stable error codes and the one root error class.

Every user-facing problem is a :class:`Diagnostic` that points at a line and
column of the scenario file, rendered mypy-style::

    specs/bad.yaml:12:9: error: unknown state component 'q'  [unknown-state]
        task: G[0,10] (norm(q[2]) <= 1)
                            ^
      hint: agent 'robot' has state components p, theta

A stage collects all of its diagnostics and raises one :class:`StlagcError`
carrying them, so a user sees every mistake of a stage at once.

Every code is registered in :mod:`stlagc_cli.codes` (severity, paper label, explanation for
``stlagc explain CODE``); building a diagnostic with an unregistered code, or with a severity
other than its registered one, raises :class:`~stlagc_cli.codes.UnregisteredCodeError`: a
bug in stlagc, reported as an internal error, never shown to the user as a diagnostic.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Iterable, Sequence

from .codes import CODES, check_code


@dataclasses.dataclass(frozen=True, slots=True)
class Span:
    """A region of a source file. Lines and columns are 1-based; ``end_*`` is exclusive."""

    file: str
    line: int
    column: int
    end_line: int
    end_column: int

    @staticmethod
    def point(file: str, line: int, column: int) -> Span:
        return Span(file, line, column, line, column + 1)


UNKNOWN_SPAN = Span("<unknown>", 0, 0, 0, 0)


class Severity(enum.StrEnum):
    ERROR = "error"
    WARNING = "warning"
    NOTE = "note"


@dataclasses.dataclass(frozen=True, slots=True)
class Diagnostic:
    """One finding. ``code`` is stable across releases; tests and users match on it."""

    code: str
    message: str
    span: Span = UNKNOWN_SPAN
    severity: Severity = Severity.ERROR
    hint: str | None = None

    def __post_init__(self) -> None:
        check_code(self.code, Severity(self.severity).value)

    def to_json(self) -> dict:
        return {
            "code": self.code,
            "severity": self.severity.value,
            "message": self.message,
            "file": self.span.file,
            "line": self.span.line,
            "column": self.span.column,
            "end_line": self.span.end_line,
            "end_column": self.span.end_column,
            "hint": self.hint,
        }


def error(code: str, message: str, span: Span = UNKNOWN_SPAN, hint: str | None = None) -> Diagnostic:
    return Diagnostic(code, message, span, Severity.ERROR, hint)


def warning(code: str, message: str, span: Span = UNKNOWN_SPAN, hint: str | None = None) -> Diagnostic:
    return Diagnostic(code, message, span, Severity.WARNING, hint)


def note(code: str, message: str, span: Span = UNKNOWN_SPAN, hint: str | None = None) -> Diagnostic:
    return Diagnostic(code, message, span, Severity.NOTE, hint)


class StlagcError(Exception):
    """Root of every error stlagc raises for a user mistake; carries all diagnostics of a stage."""

    def __init__(self, diagnostics: Diagnostic | Sequence[Diagnostic]):
        if isinstance(diagnostics, Diagnostic):
            diagnostics = [diagnostics]
        self.diagnostics: tuple[Diagnostic, ...] = tuple(diagnostics)
        first = self.diagnostics[0] if self.diagnostics else None
        super().__init__(first.message if first else "stlagc error")

    @property
    def codes(self) -> list[str]:
        return [d.code for d in self.diagnostics]


class UsageError(StlagcError):
    """A command-line mistake (exit code 2): unknown ``--set`` parameter, missing file, ..."""


class Collector:
    """Accumulates the diagnostics of one stage; ``raise_if_errors`` raises them together."""

    def __init__(self) -> None:
        self.items: list[Diagnostic] = []

    def add(self, diagnostic: Diagnostic) -> None:
        self.items.append(diagnostic)

    def extend(self, diagnostics: Iterable[Diagnostic]) -> None:
        self.items.extend(diagnostics)

    def error(self, code: str, message: str, span: Span = UNKNOWN_SPAN, hint: str | None = None) -> None:
        self.add(error(code, message, span, hint))

    def warning(self, code: str, message: str, span: Span = UNKNOWN_SPAN, hint: str | None = None) -> None:
        self.add(warning(code, message, span, hint))

    def note(self, code: str, message: str, span: Span = UNKNOWN_SPAN, hint: str | None = None) -> None:
        self.add(note(code, message, span, hint))

    @property
    def errors(self) -> list[Diagnostic]:
        return [d for d in self.items if d.severity is Severity.ERROR]

    @property
    def warnings(self) -> list[Diagnostic]:
        return [d for d in self.items if d.severity is not Severity.ERROR]

    def raise_if_errors(self, cls: type[StlagcError] = StlagcError) -> None:
        if self.errors:
            raise cls(self.items)


def render(diagnostic: Diagnostic, sources: dict[str, str] | None = None) -> str:
    """Render ``file:line:col: severity: message  [code]`` plus the source line, a caret and the hint."""
    s = diagnostic.span
    where = s.file
    if s.line >= 1:  # line 0 means "the whole file" (e.g. it does not exist): no bogus 0:0
        where += f":{s.line}" + (f":{s.column}" if s.column >= 1 else "")
    if diagnostic.span == UNKNOWN_SPAN:
        where = "stlagc"  # a command-line mistake that belongs to no file
    head = f"{where}: {diagnostic.severity.value}: {diagnostic.message}  [{diagnostic.code}]"
    lines = [head]
    text = (sources or {}).get(s.file)
    if text is not None and s.line >= 1:
        src_lines = text.splitlines()
        if s.line <= len(src_lines):
            src = src_lines[s.line - 1].rstrip("\n").expandtabs(1)
            width = 1
            if s.end_line == s.line and s.end_column > s.column:
                width = min(s.end_column - s.column, max(1, len(src) - s.column + 1))
            lines.append("    " + src)
            lines.append("    " + " " * max(0, s.column - 1) + "^" + "~" * max(0, width - 1))
    if diagnostic.hint:
        lines.append(f"  hint: {diagnostic.hint}")
    return "\n".join(lines)


def explain_footer(diagnostics: Iterable[Diagnostic]) -> str | None:
    """One line pointing at ``stlagc explain`` for the codes shown (None when there are none).

    Command-line codes (a malformed ``--set``, ``explain`` of an unknown code) say all there
    is to say in their message, so they get no footer.
    """
    codes = [c for c in dict.fromkeys(d.code for d in diagnostics) if CODES[c].stage != "command"]
    if not codes:
        return None
    if len(codes) == 1:
        return f"for more about [{codes[0]}], run: stlagc explain {codes[0]}"
    return f"for more about a code, run: stlagc explain CODE (here: {', '.join(codes)})"


def render_all(diagnostics: Iterable[Diagnostic], sources: dict[str, str] | None = None,
               footer: bool = True) -> str:
    """Every diagnostic rendered, then (``footer``) the line pointing at ``stlagc explain``."""
    diagnostics = list(diagnostics)
    lines = [render(d, sources) for d in diagnostics]
    note = explain_footer(diagnostics) if footer else None
    return "\n".join(lines + ([note] if note else []))


def explain_or_list(name: str | None) -> str:
    """``stlagc explain [NAME]``: the explanation, or the listing when ``name`` is None.

    An unknown ``name`` raises a :class:`~stlagc_cli.diagnostics.UsageError` (code
    ``unknown-code``, exit 2) whose hint suggests the nearest codes.
    """
    from .codes import explain, listing, near_matches

    if name is None:
        return listing()
    text = explain(name)
    if text is not None:
        return text
    near = near_matches(name)
    hint = (f"did you mean {' or '.join(repr(c) for c in near)}? " if near else "") + \
        "'stlagc explain' lists every code"
    raise UsageError(error("unknown-code", f"no diagnostic code '{name}'", hint=hint))
