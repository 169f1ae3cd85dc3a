"""The one progress bar of the project: tqdm, silent when progress output is off."""

from __future__ import annotations

from typing import Any, Iterable, Optional


def progress_bar(iterable: Optional[Iterable[Any]] = None, *, total: Optional[int] = None,
                 desc: str = "", unit: str = "it", enabled: bool = True, initial: int = 0,
                 leave: bool = True) -> Any:
    """Return a tqdm bar over ``iterable`` (or one updated by hand); a silent one if disabled.

    The bar supports ``update``, ``set_postfix`` and ``close`` either way.
    """
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, unit=unit, initial=initial, leave=leave,
                disable=not enabled, dynamic_ncols=True)
