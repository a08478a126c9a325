"""When an episode of a cell ends, for every environment: a fault terminates it, the time limit truncates it."""

from __future__ import annotations

import numpy as np

from glasstwin.twin.model import CellModel


def episode_end(cell: CellModel, episode_s: float, start_s: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(terminated, truncated) per cell: physics divergence ends an episode (discount 0); simulated time
    past ``episode_s`` since ``start_s`` truncates it (the cell could go on)."""
    terminated = cell.fault.copy()
    truncated = (cell.time - start_s >= episode_s) & ~terminated
    return terminated, truncated
