"""Streamed reading of delimited text cycle files (CSV, TSV, semicolon, whitespace).

What is accepted: a UTF-8 file (with or without BOM) or UTF-16 (with a BOM, as Excel's "Unicode
text" writes it, or ASCII text without one), LF or CRLF line ends, comment lines starting with
``#``, ``%`` or ``//``, a delimiter sniffed from the first rows (``,`` ``;`` tab ``|`` or runs of
blanks), a decimal comma in ``;`` or tab files, an optional header row; a data row with more
non-blank fields than the header is refused (a thousands separator). Rows are parsed one by one
into two float arrays (never a list of rows), so memory is ≈ 16 bytes per sample; the file-size
and sample caps are checked as it reads. Binary content (other NUL bytes, an Excel workbook) and
HTML pages are refused up front, naming the file. :func:`read_text_columns` returns the raw
columns and their header cells; choosing the columns and units is :mod:`hev_sim.cycles.files`' job.
"""
from __future__ import annotations

import codecs
import csv
import re
from array import array
from pathlib import Path
from typing import Iterator

from hev_sim.cycles.cycle import CycleError

SNIFF_BYTES = 8192
"""Bytes looked at to detect encoding and binary content."""
COMMENT_PREFIXES = ("#", "%", "//")
"""Lines starting with these (after blanks) are comments."""
DELIMITERS = ("\t", ";", ",", "|")
"""Delimiters tried, in order, before falling back to runs of blanks."""
MAX_LINE_CHARS = 65536
"""Longest line read, characters: a cycle row is tens of characters and a wide header a few
hundred; below the csv module's field limit (131072), so a longer line is refused here first."""
_DECIMAL_COMMA = re.compile(r"^\s*[-+]?\d+,\d*(?:[eE][-+]?\d+)?\s*$")


def detect_encoding(path: Path) -> str:
    """The text encoding to read ``path`` with; raises :class:`CycleError` for binary files."""
    with path.open("rb") as fh:
        head = fh.read(SNIFF_BYTES)
    if head.startswith(codecs.BOM_UTF8):
        return "utf-8-sig"
    if head.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        return "utf-16"
    if head.startswith(b"PK\x03\x04") or head.startswith(b"\xd0\xcf\x11\xe0"):
        raise CycleError(f"cycle file {path} is a spreadsheet workbook (zip/OLE binary), not "
                         f"text; save it as CSV (UTF-8) and load that")
    bom_less = _utf16_without_bom(head)
    if bom_less:
        return bom_less
    if head.lstrip().lower().startswith((b"<!doctype html", b"<html")):
        raise CycleError(f"cycle file {path} is an HTML page, not a cycle file (a web page saved "
                         f"instead of the raw file?); download the raw CSV/.mat and load that")
    if b"\x00" in head:
        raise CycleError(f"cycle file {path} is binary (NUL byte at offset {head.index(0)}); a "
                         f"cycle file is CSV/TSV text (UTF-8 or UTF-16), .mat or .mcap")
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:  # not just a multi-byte character cut at the sniff end
            raise CycleError(f"cycle file {path} is not UTF-8 text (byte 0x{head[exc.start]:02x} "
                             f"at offset {exc.start}); save it as UTF-8 CSV") from None
    return "utf-8"


def _utf16_without_bom(head: bytes) -> str | None:
    """'utf-16-le'/'utf-16-be' if ``head`` is ASCII text in UTF-16 without a BOM, else None."""
    n = len(head) - len(head) % 2
    if n < 8:
        return None
    even, odd = head[0:n:2], head[1:n:2]
    for text, zeros, enc in ((even, odd, "utf-16-le"), (odd, even, "utf-16-be")):
        if not zeros.strip(b"\x00") and b"\x00" not in text and text.isascii():
            return enc
    return None


def _content_lines(fh, path: Path) -> Iterator[tuple[int, str]]:
    """(line number, line) of non-blank, non-comment lines, decoding errors named."""
    lineno = 0
    try:
        for lineno, line in enumerate(fh, start=1):
            s = line.strip()
            if s and not s.startswith(COMMENT_PREFIXES):
                if len(line) > MAX_LINE_CHARS:
                    raise CycleError(f"cycle file {path}, line {lineno}: {len(line)} characters, "
                                     f"over the limit of {MAX_LINE_CHARS}; a cycle file has one "
                                     f"short row of numbers per sample")
                if "\x00" in line:
                    raise CycleError(f"cycle file {path}, line {lineno}: NUL characters; the file "
                                     f"is binary or corrupt")
                yield lineno, line.rstrip("\r\n")
    except UnicodeDecodeError as exc:
        raise CycleError(f"cycle file {path}: not valid text after line {lineno} ({exc.reason}); "
                         f"save it as UTF-8 CSV") from None


def _is_number(cell: str) -> bool:
    try:
        float(cell)
        return True
    except ValueError:
        return False


def sniff_delimiter(first: str, second: str | None) -> str | None:
    """The delimiter splitting both lines into the same ≥ 2 fields; None = blanks; '' = one column."""
    for d in DELIMITERS:
        n1 = len(next(csv.reader([first], delimiter=d)))
        if n1 >= 2 and (second is None or len(next(csv.reader([second], delimiter=d))) == n1):
            return d
    n1 = len(first.split())
    if n1 >= 2 and (second is None or len(second.split()) == n1):
        return None
    return ""


class TextColumns:
    """Header cells (or None) and a row splitter of a text cycle file, with its line iterator."""

    def __init__(self, path: Path, lines: Iterator[tuple[int, str]]):
        self.path = path
        first = next(lines, None)
        if first is None:
            raise CycleError(f"cycle file {path} has no data rows (empty or only comments)")
        second = next(lines, None)
        self.delimiter = sniff_delimiter(first[1], second[1] if second else None)
        cells = self.split(first[1])
        self.header = None if all(_is_number(c) for c in cells) else [c.strip() for c in cells]
        peek = self.split(second[1]) if second else []
        self.decimal_comma = self.delimiter in ("\t", ";") and any(
            _DECIMAL_COMMA.match(c) for c in peek)
        head = [] if self.header is not None else [first]
        self._rows = (r for part in (head, [second] if second else [], lines) for r in part)

    def split(self, line: str) -> list[str]:
        """Cells of one line."""
        if self.delimiter == "":
            return [line.strip()]
        if self.delimiter is None:
            return line.split()
        return next(csv.reader([line], delimiter=self.delimiter))

    def _late_decimal_comma(self, text: str) -> bool:
        """Switch to decimal commas when a ; or tab file shows its first one."""
        if self.delimiter in ("\t", ";") and not self.decimal_comma and _DECIMAL_COMMA.match(text):
            self.decimal_comma = True
        return self.decimal_comma and _DECIMAL_COMMA.match(text) is not None

    def read(self, cols: tuple[int, ...], max_samples: int) -> list[array]:
        """Float arrays of columns ``cols`` (0-based), streamed; errors name the line."""
        out = [array("d") for _ in cols]
        where = [0]

        def lines():
            for lineno, line in self._rows:
                where[0] = lineno
                yield line

        if self.delimiter in DELIMITERS:    # one csv reader for the whole stream (fast path)
            rows = csv.reader(lines(), delimiter=self.delimiter)
        else:
            rows = (self.split(line) for line in lines())
        width = len(self.header) if self.header is not None else None
        for cells in rows:
            lineno = where[0]
            if width is not None and len(cells) > width and any(c.strip() for c in cells[width:]):
                raise CycleError(f"cycle file {self.path}, line {lineno}: {len(cells)} fields but "
                                 f"the header has {width} ({cells!r}); a thousands separator or "
                                 f"a decimal comma in a ',' file? use '.' decimals and no "
                                 f"thousands separator")
            for arr, c in zip(out, cols):
                if c >= len(cells):
                    raise CycleError(f"cycle file {self.path}, line {lineno}: {len(cells)} "
                                     f"field(s), column {c + 1} is missing")
                text = cells[c].strip()
                if self.decimal_comma:
                    text = text.replace(",", ".")
                try:
                    arr.append(float(text))
                except ValueError:
                    if self._late_decimal_comma(text):   # "0;0" rows first, "1;15,5" later
                        arr.append(float(text.replace(",", ".")))
                        continue
                    raise CycleError(f"cycle file {self.path}, line {lineno}: {cells[c]!r} is not "
                                     f"a number (column {c + 1})") from None
            if len(out[0]) > max_samples:
                raise CycleError(f"cycle file {self.path}: more than max_samples = {max_samples} "
                                 f"rows; raise the cap (max_samples=…) for a longer trace")
        return out


def open_text(path: Path):
    """Open a text cycle file for :class:`TextColumns` (encoding detected, universal newlines)."""
    return path.open("r", encoding=detect_encoding(path), newline=None, errors="strict")


def read_text_columns(path: Path, choose, max_samples: int) -> tuple[list[array], object]:
    """Stream ``path``; ``choose(TextColumns) -> (cols, info)`` picks the columns after the header.

    Returns the float arrays of the chosen columns and ``info``.
    """
    with open_text(path) as fh:
        try:
            tc = TextColumns(path, _content_lines(fh, path))
            cols, info = choose(tc)
            arrays = tc.read(cols, max_samples)
        except csv.Error as exc:          # e.g. a quote never closed gathers lines into a field
            raise CycleError(f"cycle file {path}: not readable as delimited text ({exc}); a quote "
                             f"(\") never closed? remove it or close it on the same line") from None
    if len(arrays[0]) < 2:
        head = (f" after the header line {tc.header!r}" if tc.header is not None else "")
        raise CycleError(f"cycle file {path}: needs ≥ 2 data rows, found {len(arrays[0])}{head}")
    return arrays, info
