"""Terminal-safe rendering of user text (labels, scene ids, paths, utterances, error messages).

Text from files and arguments is never read as rich markup (``[/]`` is printed as is, brackets never
vanish), control characters and escape sequences are shown escaped (``\\x1b``) instead of reaching the
terminal, and very long values are cut with a note of their length.
"""

from __future__ import annotations

import unicodedata

from rich.markup import escape

MAX_SHOWN_CHARS = 500


def printable(text: object, max_chars: int = MAX_SHOWN_CHARS) -> str:
    """``text`` with control / format characters escaped and cut to ``max_chars`` characters."""
    s = str(text)
    cut = len(s) > max_chars
    if cut:
        s = s[:max_chars]
    out = []
    for ch in s:
        if ch in "\n\t":
            out.append(ch)
        elif unicodedata.category(ch) in ("Cc", "Cf", "Cs", "Co", "Cn") or ch == "\x7f":
            code = ord(ch)
            out.append(f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}")
        else:
            out.append(ch)
    r = "".join(out)
    if cut:
        r += f"… ({len(str(text))} characters)"
    return r


def safe(text: object, max_chars: int = MAX_SHOWN_CHARS) -> str:
    """``printable(text)`` escaped for rich markup: safe to interpolate into a markup string."""
    return escape(printable(text, max_chars))
