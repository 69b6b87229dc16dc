"""What every section uses: the repository root, the :class:`Output` a section reports to, timing."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the checkout (bench/run.py puts it on sys.path)


@dataclass
class Output:
    """What a section hands the runner besides its detail dict: headline figures, table rows, skips."""

    section: str
    figures: dict = field(default_factory=dict)
    rows: list = field(default_factory=list)
    skipped: list = field(default_factory=list)

    def figure(self, key: str, value) -> None:
        """Set headline figure ``key`` (must be in the section's ``FIGURES``)."""
        self.figures[key] = value

    def row(self, name: str, value, unit: str = "") -> None:
        """Add a row to the printed table."""
        self.rows.append((self.section, name, value, unit))

    def skip(self, key: str) -> None:
        """Record that detail ``key`` is left out on purpose (listed in ``"skipped"`` as ``section.key``)."""
        self.skipped.append(f"{self.section}.{key}")


def best_of(func: Callable[[], object], repeats: int) -> tuple[float, object]:
    """Smallest wall time of ``repeats`` calls [s] and the last result."""
    best = float("inf")
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = func()
        best = min(best, time.perf_counter() - t0)
    return best, out
