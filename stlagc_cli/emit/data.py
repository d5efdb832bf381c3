"""Numbers and arrays as Python source text that round-trips exactly.

Small arrays are printed inline (``np.array([...], dtype=...)``, every float through
``repr`` so it reads back bit for bit); large ones (a 1000-room ring has several arrays of
1000 entries) go into one zlib-compressed, base64-encoded blob at the end of the
program, with a table of (name, dtype, shape, offset). Nothing depends on the clock or
on dictionary order, so the same plan always gives the same program text.
"""

from __future__ import annotations

import base64
import zlib

import numpy as np

#: Arrays with more entries than this go into the blob.
INLINE_LIMIT = 32
_LINE = 76


def num(v) -> str:
    """A float or int literal that reads back exactly (``nan``/``inf`` spelled ``np.nan``/``np.inf``)."""
    if isinstance(v, (bool, np.bool_)):
        return "True" if v else "False"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    f = float(v)
    if np.isnan(f):
        return "np.nan"
    if np.isinf(f):
        return "np.inf" if f > 0 else "-np.inf"
    text = repr(f)
    return f"({text})" if text.startswith("-") else text


def _nested(a: np.ndarray) -> str:
    if a.ndim == 0:
        return _bare(a.item())
    return "[" + ", ".join(_nested(r) for r in a) + "]"


def _bare(v) -> str:
    s = num(v)
    return s[1:-1] if s.startswith("(") else s


def _dtype(a: np.ndarray) -> str:
    if a.dtype == np.bool_:
        return "bool"
    if a.dtype.kind == "i":
        return f"np.int{a.dtype.itemsize * 8}"
    if a.dtype.kind == "f" and a.dtype.itemsize == 8:
        return "np.float64"
    raise TypeError(f"cannot embed an array of dtype {a.dtype}")


def literal(a: np.ndarray) -> str:
    """``np.array([...], dtype=...)`` (shape kept, including 0-d and empty arrays)."""
    a = np.asarray(a)
    if a.size == 0:
        return f"np.zeros({tuple(a.shape)!r}, dtype={_dtype(a)})"
    return f"np.array({_nested(a)}, dtype={_dtype(a)})"


class ArrayTable:
    """Named module-level arrays of the emitted program, deduplicated by content."""

    def __init__(self, inline_limit: int = INLINE_LIMIT):
        self.inline_limit = inline_limit
        self.definitions: list[tuple[str, str, str, str]] = []  # (section, name, expression, comment)
        self._by_content: dict[tuple, str] = {}
        self._names: set[str] = set()
        self._blob: list[tuple[str, np.ndarray]] = []

    def _fresh(self, base: str) -> str:
        if base.endswith("#"):  # numbered names: K0, K1, ...
            k = 0
            while f"{base[:-1]}{k}" in self._names:
                k += 1
            self._names.add(f"{base[:-1]}{k}")
            return f"{base[:-1]}{k}"
        name, k = base, 1
        while name in self._names:
            k += 1
            name = f"{base}_{k}"
        self._names.add(name)
        return name

    def expression(self, name: str, a: np.ndarray) -> str:
        """Source text that evaluates to ``a``: inline when small, else a read from the blob."""
        a = np.ascontiguousarray(a)
        if a.size <= self.inline_limit:
            return literal(a)
        self._blob.append((name, a))
        return f"_BLOB[{name!r}]"

    def add(self, base: str, a: np.ndarray, comment: str = "", share: bool = True) -> str:
        """Define ``a`` under a fresh name derived from ``base`` and return the name.

        With ``share``, an array equal (dtype, shape and bytes) to one already defined
        returns that name instead.
        """
        a = np.ascontiguousarray(a)
        key = (a.dtype.str, a.shape, a.tobytes())
        if share and key in self._by_content:
            return self._by_content[key]
        name = self._fresh(base)
        self.definitions.append(("constants", name, self.expression(name, a), comment))
        if share:
            self._by_content[key] = name
        return name

    def define(self, name: str, a: np.ndarray, comment: str = "", section: str = "data") -> str:
        """Define ``a`` under exactly ``name`` (for the arrays a reader looks for)."""
        if name in self._names:
            raise ValueError(f"array name {name} defined twice")
        self._names.add(name)
        self.definitions.append((section, name, self.expression(name, np.ascontiguousarray(a)), comment))
        return name

    def source(self, section: str) -> str:
        out = []
        for sec, name, expr, comment in self.definitions:
            if sec == section:
                out.append(f"{name} = {expr}" + (f"  # {comment}" if comment else ""))
        return "\n".join(out)

    # ------------------------------------------------------------------ the blob
    def blob_source(self) -> str:
        """The decoder and the data; empty when every array was printed inline."""
        if not self._blob:
            return "_BLOB = {}\n"
        table, chunks, offset = [], [], 0
        for name, a in self._blob:
            le = a.astype(a.dtype.newbyteorder("<"), copy=False)
            raw = le.tobytes()
            table.append(f"    ({name!r}, {le.dtype.str!r}, {tuple(a.shape)!r}, {offset}),")
            chunks.append(raw)
            offset += len(raw)
        data = base64.b64encode(zlib.compress(b"".join(chunks), 9)).decode("ascii")
        lines = [data[k:k + _LINE] for k in range(0, len(data), _LINE)]
        body = "\n".join(f'    "{ln}"' for ln in lines)
        return (
            "# Large arrays: little-endian bytes, zlib-compressed, base64 (name, dtype, shape, byte offset).\n"
            "_BLOB_TABLE = [\n" + "\n".join(table) + "\n]\n"
            "_BLOB_DATA = (\n" + body + "\n)\n\n\n"
            "def _unpack_blob():\n"
            "    raw = zlib.decompress(base64.b64decode(_BLOB_DATA))\n"
            "    out = {}\n"
            "    for name, dtype, shape, offset in _BLOB_TABLE:\n"
            "        dt = np.dtype(dtype)\n"
            "        count = int(np.prod(shape, dtype=np.int64))\n"
            "        arr = np.frombuffer(raw, dtype=dt, count=count, offset=offset).reshape(shape)\n"
            "        out[name] = arr.astype(dt.newbyteorder('='))\n"
            "    return out\n\n\n"
            "_BLOB = _unpack_blob()\n"
        )
