"""The paper's discrete action set, and its decoding for one cell or for N cells at once.

Actions are numbered ``rotate_to_<chamber k>`` (0..K-1), then ``get_hand<h>`` and ``put_hand<h>`` per
hand, then ``wait``. The model, both engines, the masks, the scripted policies and the brain's
contract all use this numbering.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Action kinds, as integer codes (vectorized decoding) and as the names the event log uses.
ROTATE, GET, PUT, WAIT = 0, 1, 2, 3
KIND_NAMES = ("rotate", "get", "put", "wait")


@dataclass(frozen=True)
class ActionSpace:
    """Rotate to chamber k, get/put with hand h, wait."""

    n_chambers: int
    n_hands: int

    @property
    def n(self) -> int:
        return self.n_chambers + 2 * self.n_hands + 1

    def rotate(self, k: int) -> int:
        return k

    def get(self, h: int) -> int:
        return self.n_chambers + 2 * h

    def put(self, h: int) -> int:
        return self.n_chambers + 2 * h + 1

    @property
    def wait(self) -> int:
        return self.n - 1

    def decode(self, a: int) -> tuple[str, int]:
        """('rotate', k), ('get', h), ('put', h) or ('wait', -1); a clear error when out of range."""
        if not 0 <= a < self.n:
            raise ValueError(f"action {a} is out of range: this cell has {self.n} actions (0..{self.n - 1})")
        kind, arg = self.decode_many(np.array([a]))
        return KIND_NAMES[int(kind[0])], int(arg[0])

    def decode_many(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Kind codes (ROTATE, GET, PUT, WAIT) and arguments (chamber, hand or -1) of in-range actions."""
        a = np.asarray(actions, dtype=np.int64)
        K = self.n_chambers
        hand, odd = np.divmod(a - K, 2)
        kind = np.where(a < K, ROTATE, np.where(a == self.n - 1, WAIT, np.where(odd == 0, GET, PUT)))
        arg = np.where(kind == ROTATE, a, np.where(kind == WAIT, -1, hand))
        return kind, arg

    def names(self, chamber_names: list[str]) -> list[str]:
        out = [f"rotate_to_{c}" for c in chamber_names]
        for h in range(self.n_hands):
            out += [f"get_hand{h}", f"put_hand{h}"]
        return out + ["wait"]
