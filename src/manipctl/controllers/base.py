"""The one controller interface.

A controller is described by a ``Controller`` record: its registry name, the kernel law it
dispatches to (``manipctl.kernels.control``), its source, and a frozen dataclass of gains.
A gains class implements ``pack(n) -> float64 vector`` (the law's layout) and may implement
``state_size(n)`` (default 0) for laws with a state of their own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Controller:
    name: str
    kind: int                 # kernel dispatch id
    title: str
    source: str               # citation
    equations: str            # what it implements, in the source's numbering
    gains: type               # frozen dataclass of gains, defaults = the shipped gains
    requires_funnel: bool = False   # the law is undefined outside the funnel: stop there
    stand_in_for: str = ""    # the letter's comparison law this one stands in for

    def pack(self, gains, n: int) -> np.ndarray:
        return np.ascontiguousarray(gains.pack(n), dtype=np.float64)

    def state_size(self, gains, n: int) -> int:
        size = getattr(gains, "state_size", None)
        return int(size(n)) if size else 0

    @property
    def stand_in_note(self) -> str:
        """The phrase naming the law this one stands in for (empty when none)."""
        return f"stand-in for the letter's {self.stand_in_for}" if self.stand_in_for else ""
