"""Markdown table cells: names escaped so that a report's tables keep their columns (report, compare)."""
from __future__ import annotations

__all__ = ["md_escape"]


def md_escape(text: object) -> str:
    """A name as one Markdown table cell: '\\' and '|' escaped (a bare '|' would start a new column),
    control characters written as escapes (a newline would end the row). Plain names are unchanged."""
    text = str(text).replace("\\", "\\\\").replace("|", "\\|")
    return "".join(ch.encode("unicode_escape").decode("ascii") if ord(ch) < 32 or ord(ch) == 127 else ch
                   for ch in text)
