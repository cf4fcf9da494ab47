"""Progress bars for long commands: tqdm on stderr when it is a terminal, nothing at all otherwise."""

from __future__ import annotations

import sys
from typing import Any, Callable


class _Quiet:
    """What a bar is when stderr is not a terminal: every call does nothing."""

    n = 0
    total = None

    def update(self, n: int = 1) -> None:
        """Nothing."""

    def update_to(self, n: int) -> None:
        """Nothing."""

    def set_description_str(self, desc: str) -> None:
        """Nothing."""

    def reset(self, total: int | None = None) -> None:
        """Nothing."""

    def close(self) -> None:
        """Nothing."""

    def __enter__(self) -> "_Quiet":
        return self

    def __exit__(self, *exc: object) -> None:
        return None


def on_terminal() -> bool:
    """True when stderr is an interactive terminal (where a bar belongs)."""
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced or closed stderr
        return False


def bar(total: int | None, desc: str, unit: str = "step", enabled: bool = True) -> Any:
    """A tqdm bar on stderr (closed by the caller, or used as a context manager); a silent one off a terminal.

    The bar has update(k) and update_to(done), so a callback reporting a running count can drive it.
    """
    if not (enabled and on_terminal()):
        return _Quiet()
    from tqdm import tqdm

    b = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=False, dynamic_ncols=True)
    b.update_to = lambda done: b.update(done - b.n)  # type: ignore[attr-defined]
    return b


def counter(b: Any) -> Callable[[int], None] | None:
    """The bar's update_to as a callback, or None for a silent bar (so callers skip the work of reporting)."""
    return None if isinstance(b, _Quiet) else b.update_to
