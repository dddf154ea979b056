"""A/B sample files: the CSV `balloon sample` writes, and the seed's legacy text format.

CSV: a header naming at least the columns ``a`` and ``b``; the optional columns
``frame, row, col, side, t`` are what `balloon sample` adds. Legacy: lines of
``(a, b)`` tuples, e.g. ``(-23, 15), (-24, 16), (-22, 15),`` (three per line in
the seed's sampler output).

Junk lines (torn, garbled or not numbers) are skipped and counted; the numbers
of the first few are kept for the report. A value that parses but is NaN or
infinite is an error, as is a file with no usable pair.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from balloon_cli.errors import SampleError
from balloon_cli.fsio import atomic_writer

#: Columns `balloon sample` writes, in this order; only ``a`` and ``b`` are required.
CSV_COLUMNS = ("a", "b", "frame", "row", "col", "side", "t")
#: How many skipped line numbers a SampleSet remembers for the report.
MAX_REPORTED_LINES = 5

_NUM = r"[^\s,()]+"
_TUPLE = re.compile(rf"\(\s*({_NUM})\s*,\s*({_NUM})\s*\)")
_LEGACY_LINE = re.compile(rf"^\s*(?:\(\s*{_NUM}\s*,\s*{_NUM}\s*\)\s*,?\s*)+$")


@dataclass(frozen=True, eq=False)
class SampleSet:
    """The usable (a, b) pairs of one or more sample files.

    Attributes:
        ab: float64 array of shape (n, 2): columns a and b (LAB A/B units).
        sources: (file name, sha256 of its bytes) for each file read.
        format: ``csv``, ``legacy`` or ``mixed``.
        lines_skipped: how many junk lines were skipped in all.
        skipped_examples: (file name, line number) of the first few skipped lines.
    """

    ab: NDArray[np.float64]
    sources: tuple[tuple[str, str], ...]
    format: str
    lines_skipped: int
    skipped_examples: tuple[tuple[str, int], ...]

    @property
    def n(self) -> int:
        return int(self.ab.shape[0])

    def skipped_summary(self) -> str | None:
        """One line about the skipped lines, or None when none were skipped."""
        if not self.lines_skipped:
            return None
        where = ", ".join(f"{name}:{line}" for name, line in self.skipped_examples)
        noun = "line" if self.lines_skipped == 1 else "lines"
        return f"skipped {self.lines_skipped} unreadable {noun} (first: {where})"


def _number(text: str, name: str, origin: str, lineno: int) -> float | None:
    """Parse one value; None for junk, SampleError for NaN/inf."""
    try:
        value = float(text)
    except ValueError:
        return None
    if not math.isfinite(value):
        raise SampleError(f"{origin}:{lineno}: {name} = {text.strip()} is not a finite number",
                          hint="remove the line or re-sample")
    return value


def _decode(raw: bytes, origin: str) -> str:
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise SampleError(f"{origin}:{line}: not UTF-8 text (undecodable byte "
                          f"0x{raw[exc.start]:02x} at offset {exc.start})",
                          hint="is this a sample file? balloon reads CSV or (a, b) text") from None
    return text.removeprefix("\ufeff")


def _parse_legacy(lines: Sequence[str], origin: str, first: int,
                  skipped: list[int]) -> list[tuple[float, float]]:
    pairs: list[tuple[float, float]] = []
    for lineno, line in enumerate(lines, start=first):
        if not line.strip():
            continue
        if not _LEGACY_LINE.match(line):
            skipped.append(lineno)
            continue
        row = []
        for a_text, b_text in _TUPLE.findall(line):
            a = _number(a_text, "a", origin, lineno)
            b = _number(b_text, "b", origin, lineno)
            if a is None or b is None:
                row = None
                break
            row.append((a, b))
        if row is None:
            skipped.append(lineno)
        else:
            pairs.extend(row)
    return pairs


def _parse_csv(lines: Sequence[str], origin: str, header_lineno: int,
               skipped: list[int]) -> list[tuple[float, float]] | NDArray[np.float64]:
    # Plain comma splitting: sample CSVs hold numbers and bare words, never quoted commas,
    # and a stray quote or NUL in a torn line must make that line junk, not the file.
    header = [h.strip().strip('"').lower() for h in lines[0].split(",")]
    if len(set(header)) != len(header):
        raise SampleError(f"{origin}:{header_lineno}: repeated column in CSV header {header}")
    ia, ib = header.index("a"), header.index("b")
    width = len(header)
    fast = _parse_csv_fast(lines[1:], width, ia, ib)
    if fast is not None:
        return fast
    pairs: list[tuple[float, float]] = []
    for lineno, line in enumerate(lines[1:], start=header_lineno + 1):
        if not line.strip():
            continue
        fields = line.split(",")
        if len(fields) != width:
            skipped.append(lineno)
            continue
        a = _number(fields[ia], "a", origin, lineno)
        b = _number(fields[ib], "b", origin, lineno)
        if a is None or b is None:
            skipped.append(lineno)
            continue
        pairs.append((a, b))
    return pairs


def _parse_csv_fast(rows: Sequence[str], width: int, ia: int, ib: int) -> NDArray | None:
    """numpy's C parser for the common case of a clean file; None sends it to the careful path."""
    body = "\n".join(rows)
    n_rows = sum(1 for row in rows if row.strip())
    if n_rows == 0 or body.count(",") != n_rows * (width - 1):
        return None
    try:
        ab = np.loadtxt(io.StringIO(body), delimiter=",", usecols=(ia, ib), dtype=np.float64,
                        comments=None, ndmin=2)
    except ValueError:
        return None
    if ab.shape[0] != n_rows or not np.isfinite(ab).all():
        return None
    return ab


def _looks_like_header(line: str) -> bool:
    return {"a", "b"} <= {h.strip().strip('"').lower() for h in line.split(",")}


def parse_text(text: str, origin: str = "<text>") -> tuple[str, NDArray[np.float64], list[int]]:
    """Parse sample text of either format.

    Returns:
        (format, ab array of shape (n, 2), skipped line numbers).

    Raises:
        SampleError: empty text, an unrecognised first line, a NaN/inf value.
    """
    # Split on \n only, so line numbers match what an editor shows.
    lines = text.replace("\r\n", "\n").split("\n")
    first = next((i for i, line in enumerate(lines) if line.strip()), None)
    if first is None:
        raise SampleError(f"{origin}: the file is empty",
                          hint="record samples with: balloon sample -o FILE.csv")
    skipped: list[int] = []
    head = lines[first]
    if "(" in head:
        fmt = "legacy"
        pairs = _parse_legacy(lines[first:], origin, first + 1, skipped)
    elif _looks_like_header(head):
        fmt = "csv"
        pairs = _parse_csv(lines[first:], origin, first + 1, skipped)
    else:
        raise SampleError(f"{origin}:{first + 1}: not a sample file: the first line is neither a "
                          f"CSV header with columns a,b nor (a, b) tuples",
                          hint="a CSV starts with a header line such as: a,b")
    ab = np.asarray(pairs, dtype=np.float64).reshape(-1, 2)
    return fmt, ab, skipped


def read_samples(paths: str | os.PathLike[str] | Iterable[str | os.PathLike[str]]) -> SampleSet:
    """Read one or more sample files (CSV or legacy text) into one SampleSet.

    Raises:
        SampleError: a missing or unreadable file, undecodable bytes, NaN/inf values, or no
            usable pair in a file.

    Example:
        >>> s = read_samples("green_center.txt")  # doctest: +SKIP
        >>> s.ab.shape
        (11274, 2)
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    paths = [Path(p) for p in paths]
    if not paths:
        raise SampleError("no sample file given", hint="pass one or more .csv or .txt files")
    arrays, sources, formats = [], [], set()
    skipped_total = 0
    examples: list[tuple[str, int]] = []
    for path in paths:
        try:
            raw = path.read_bytes()
        except FileNotFoundError:
            raise SampleError(f"sample file {path} not found") from None
        except IsADirectoryError:
            raise SampleError(f"{path} is a directory, not a sample file") from None
        except OSError as exc:
            raise SampleError(f"cannot read {path}: {exc.strerror or exc}") from None
        text = _decode(raw, str(path))
        fmt, ab, skipped = parse_text(text, str(path))
        if ab.shape[0] == 0:
            detail = f" ({len(skipped)} unreadable lines)" if skipped else ""
            raise SampleError(f"{path}: no usable (a, b) pair{detail}",
                              hint="a CSV needs numeric a,b columns; legacy lines look like "
                                   "(a, b), (a, b),")
        arrays.append(ab)
        sources.append((path.name, hashlib.sha256(raw).hexdigest()))
        formats.add(fmt)
        skipped_total += len(skipped)
        for line in skipped:
            if len(examples) < MAX_REPORTED_LINES:
                examples.append((path.name, line))
    return SampleSet(
        ab=np.concatenate(arrays) if len(arrays) > 1 else arrays[0],
        sources=tuple(sources),
        format=formats.pop() if len(formats) == 1 else "mixed",
        lines_skipped=skipped_total,
        skipped_examples=tuple(examples),
    )


def format_csv(ab: NDArray[np.floating] | Sequence[Sequence[float]],
               extra: dict[str, Sequence[object]] | None = None) -> str:
    """CSV text with header ``a,b`` and any of the optional columns, in CSV_COLUMNS order."""
    ab = np.asarray(ab, dtype=np.float64).reshape(-1, 2)
    extra = extra or {}
    unknown = sorted(set(extra) - set(CSV_COLUMNS[2:]))
    if unknown:
        raise ValueError(f"unknown sample column {unknown[0]!r}; valid: {', '.join(CSV_COLUMNS)}")
    columns = ["a", "b"] + [c for c in CSV_COLUMNS[2:] if c in extra]
    for name in columns[2:]:
        if len(extra[name]) != ab.shape[0]:
            raise ValueError(f"column {name!r} has {len(extra[name])} values for {ab.shape[0]} rows")
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for i, (a, b) in enumerate(ab):
        writer.writerow([_fmt(a), _fmt(b)] + [extra[c][i] for c in columns[2:]])
    return buf.getvalue()


def _fmt(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else repr(float(x))


def write_csv(path: str | os.PathLike[str], ab: NDArray[np.floating] | Sequence[Sequence[float]],
              extra: dict[str, Sequence[object]] | None = None) -> None:
    """Write a sample CSV atomically (a failed write leaves any existing file as it was)."""
    text = format_csv(ab, extra)
    with atomic_writer(path, "w") as handle:
        handle.write(text)
