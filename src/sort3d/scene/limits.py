"""Input limits: every size, length, range and depth sort3d accepts, in one place.

Inputs past a limit are rejected at the edge (loaders, the CLI, the engine's arguments) with an error
that names the value and the limit; inside, code may rely on them (e.g. coordinates are small enough
that squared distances of any two points stay finite). ``docs/limits.md`` lists them for users.
"""

from __future__ import annotations

import math
from typing import Any

#: largest absolute coordinate (metres) of any box corner, free-space point, region or robot pose:
#: 100 km covers any building or campus map; beyond it squared distances lose precision.
MAX_COORD_M = 1.0e5
#: largest box / region extent along one axis (metres)
MAX_SIZE_M = 1.0e4
#: object and region ids are signed 64-bit integers
MIN_ID = -(2**63)
MAX_ID = 2**63 - 1
#: characters in a label (after stripping) and in a caption
MAX_LABEL_CHARS = 200
MAX_CAPTION_CHARS = 10_000
#: objects per scene, free-space points per scene
MAX_OBJECTS = 1_000_000
MAX_FREE_POINTS = 20_000_000
#: bytes of one scene or statements file read into memory
MAX_FILE_BYTES = 2 * 1024**3
#: nesting depth of JSON documents (scene files, statement files, list columns): the parser's own
#: recursion limit (about 1,000 levels); deeper documents are refused with a clear error
MAX_JSON_DEPTH = 1000


def id_in_range(value: int) -> bool:
    return MIN_ID <= value <= MAX_ID


def coord_problem(values: Any) -> str | None:
    """Why a sequence of coordinates is out of range (None when every value is finite and within
    ``MAX_COORD_M``)."""
    for x in values:
        xf = float(x)
        if not math.isfinite(xf):
            return f"contains a non-finite value ({x})"
        if abs(xf) > MAX_COORD_M:
            return f"has {x:g}, outside the accepted range ±{MAX_COORD_M:g} m"
    return None


def loads_json(text: str | bytes) -> Any:
    """``json.loads`` that turns excessive nesting into ``ValueError`` (never ``RecursionError``)."""
    import json

    try:
        obj = json.loads(text)
    except RecursionError:
        raise ValueError(f"JSON nested too deeply (more than about {MAX_JSON_DEPTH} levels)") from None
    return obj


def check_regular_file(path: Any) -> str | None:
    """Why ``path`` cannot be read as a data file (None when it is a regular file within
    ``MAX_FILE_BYTES``). Named pipes, devices and sockets are refused: reading them can block forever."""
    import os
    import stat

    try:
        st = os.stat(path)
    except FileNotFoundError:
        return "no such file"
    except OSError as e:
        return f"cannot read it ({e.strerror})"
    if stat.S_ISDIR(st.st_mode):
        return "is a folder, not a file"
    if not stat.S_ISREG(st.st_mode):
        return "is not a regular file (a pipe, device or socket); sort3d reads only regular files"
    if st.st_size > MAX_FILE_BYTES:
        return f"is {st.st_size} bytes, more than the {MAX_FILE_BYTES} accepted"
    return None
