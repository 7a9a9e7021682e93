"""Reading user files with one-line errors (no evaluation of their text).

Every reader raises :class:`flexctl.errors.ParameterError` naming the option or key the file came
from, the path, and what went wrong, e.g. ``--scenario: cannot be read (No such file or
directory) (got 'run.toml')``.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from flexctl.errors import ParameterError

__all__ = ["read_text", "parse_toml", "read_toml"]


def read_text(path: str | Path, field: str) -> str:
    """Return the UTF-8 text of ``path``; ``field`` names where the path came from."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ParameterError(field, str(p), "cannot be read (not UTF-8 text)") from None
    except OSError as exc:
        raise ParameterError(field, str(p), f"cannot be read ({exc.strerror})") from None


def parse_toml(text: str, source: str) -> dict[str, Any]:
    """Parse TOML ``text``; ``source`` (a path or an option name) heads the error message."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(source, "", f"is not valid TOML ({exc})", show_value=False) from None


def read_toml(path: str | Path, field: str) -> dict[str, Any]:
    """Read and parse the TOML file ``path`` (see :func:`read_text`, :func:`parse_toml`)."""
    return parse_toml(read_text(path, field), str(path))
