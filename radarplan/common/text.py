"""User text printed literally: control characters shown as escapes, never sent raw."""

from __future__ import annotations

import unicodedata


def literal(text: object) -> str:
    """``text`` with every control or format character (ESC, NUL, newline, bidi marks)
    written as a Python escape, so a terminal shows what was written and one line stays
    one line."""
    out = []
    for ch in str(text):
        if unicodedata.category(ch)[0] == "C":
            out.append(ch.encode("unicode_escape").decode("ascii"))
        else:
            out.append(ch)
    return "".join(out)


def has_control(text: str) -> bool:
    return any(unicodedata.category(ch)[0] == "C" for ch in text)


def count(n: int, noun: str) -> str:
    """'1 radar', '2 radars'."""
    return f"{n} {noun}" + ("" if n == 1 else "s")
