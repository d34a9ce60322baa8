"""The one root of sort3d's domain errors.

Every error a user can cause with bad input (a malformed scene file, an unknown tool or label, a bad
program, a bad benchmark file, bad LLM settings, a request that cannot be served) is a
``Sort3DError``. It subclasses ``ValueError`` so callers that already catch ``ValueError`` keep
working. The message is written for the user: the CLI prints it as is (``cli/base.py`` maps error
classes to exit codes in one place) and the service returns it in its error body.

This module imports nothing from the package, so every layer may use it.
"""

from __future__ import annotations


class Sort3DError(ValueError):
    """A domain error with a user-facing message (bad input, not a bug)."""

    #: the CLI's exit code for this kind of error (see ``sort3d.cli.base.exit_code_for``)
    exit_code: int = 2
