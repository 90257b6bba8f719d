"""Text bound for a terminal, made safe when it carries strings from files or the command line."""

from __future__ import annotations


def printable(text: object) -> str:
    """`text` with control characters (newlines, ANSI escapes) written as escapes: a name or a
    path from a file cannot break a line, forge one, or recolour the terminal."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode() for c in str(text))
