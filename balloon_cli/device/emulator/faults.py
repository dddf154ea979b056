"""Fault injection on the emulated USB link: drop, corrupt or insert bytes, or cut the cable."""

from __future__ import annotations

import random
from dataclasses import dataclass


@dataclass(frozen=True)
class Faults:
    """What goes wrong on the device→host direction of an emulated link.

    Args:
        drop: probability that a byte is lost.
        corrupt: probability that a byte has one random bit flipped.
        garbage: probability that a random byte is inserted before a byte.
        disconnect_after: the link dies after this many bytes went to the host (None: never).
        seed: seed of the random generator, so a faulty run is reproducible.

    Example:
        >>> Faults(drop=0.01, seed=3).active
        True
    """

    drop: float = 0.0
    corrupt: float = 0.0
    garbage: float = 0.0
    disconnect_after: int | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("drop", "corrupt", "garbage"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {value!r}")
        if self.disconnect_after is not None and self.disconnect_after < 0:
            raise ValueError(f"disconnect_after must be >= 0, got {self.disconnect_after!r}")

    @property
    def active(self) -> bool:
        """True if any fault is configured."""
        return bool(self.drop or self.corrupt or self.garbage or self.disconnect_after is not None)


class FaultInjector:
    """Applies :class:`Faults` to a byte stream, one chunk at a time."""

    def __init__(self, faults: Faults) -> None:
        self.faults = faults
        self._rng = random.Random(faults.seed)
        self.passed = 0

    def budget(self) -> int | None:
        """How many more bytes may pass before the cable is cut (None: unlimited)."""
        if self.faults.disconnect_after is None:
            return None
        return max(0, self.faults.disconnect_after - self.passed)

    def apply(self, data: bytes) -> bytes:
        self.passed += len(data)
        f = self.faults
        if not (f.drop or f.corrupt or f.garbage):
            return data
        out = bytearray()
        rng = self._rng
        for byte in data:
            if f.garbage and rng.random() < f.garbage:
                out.append(rng.randrange(256))
            if f.drop and rng.random() < f.drop:
                continue
            if f.corrupt and rng.random() < f.corrupt:
                byte ^= 1 << rng.randrange(8)
            out.append(byte)
        return bytes(out)
