"""The one error type of the image path: bad frames, bad camera files, unreachable VLM servers."""

from __future__ import annotations

from ..errors import Sort3DError


class CaptionError(Sort3DError):
    """A captioning request cannot be served; the message names the file / setting and the problem."""


def missing_extra(extra: str, what: str, exc: BaseException) -> CaptionError:
    """The error for a missing optional dependency, with the install hint."""
    return CaptionError(f"{what} needs the {extra} extra: pip install 'sort3d[{extra}]' ({exc})")
