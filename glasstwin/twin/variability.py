"""What varies in a cell from glass to glass and hour to hour: the recipe's random parts, drawn from streams.

* process times: a gamma distribution with the chamber's mean ``process_time_s`` and coefficient of
  variation ``process_time_cv``, clipped to ``[process_time_min_s, process_time_max_s]`` when given
  (gamma: positive, and its shape follows the CV alone, 1 / cv^2);
* chamber faults: exponential times between failures (mean ``mtbf_h``) and to repair (mean ``mttr_min``);
* input jitter (``line.input_jitter_s``): uniform, as before.

Every cell has its own streams, one per purpose and chamber, seeded from (run seed, cell, purpose,
chamber): a cell's draws do not depend on how many cells run beside it, nor on the order in which the
engine happens to process a process end and a fault, so the physics and timed engines draw the same
numbers under one seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from glasstwin.recipe import Recipe, Role

# Stream purposes (the third element of a stream's seed; the arrival stream is seeded by (seed, cell) alone).
PROCESS_STREAM, FAULT_STREAM = 1, 2


@dataclass(frozen=True)
class ChamberRandomness:
    """Per-station parameters (arrays over the K stations, in recipe order; neutral values where unused)."""

    mean_s: np.ndarray  # mean process time (0 for loader and unloader)
    cv: np.ndarray
    min_s: np.ndarray  # lower clip (0: none)
    max_s: np.ndarray  # upper clip (inf: none)
    clean_every: np.ndarray  # glasses between cleanings (0: never)
    clean_time_s: np.ndarray
    max_wait_s: np.ndarray  # residency limit of a processed glass (inf: none)
    mtbf_s: np.ndarray  # mean time between failures (inf: never fails)
    mttr_s: np.ndarray  # mean time to repair
    scrap_on_fault: np.ndarray  # bool: a fault scraps the glass inside (else it is held and resumes)

    @property
    def varies(self) -> bool:
        return bool((self.cv > 0).any())

    @property
    def cleans(self) -> bool:
        return bool((self.clean_every > 0).any())

    @property
    def fails(self) -> bool:
        return bool(np.isfinite(self.mtbf_s).any())

    def availability(self) -> np.ndarray:
        """Long-run fraction of time each station is not failed: MTBF / (MTBF + MTTR)."""
        fails = np.isfinite(self.mtbf_s)
        return np.divide(self.mtbf_s, self.mtbf_s + self.mttr_s, out=np.ones(len(self.mtbf_s)), where=fails)

    def expected_process_s(self) -> np.ndarray:
        """The mean of each station's (clipped) process-time distribution."""
        return np.array(
            [
                clipped_gamma_mean(float(m), float(c), float(lo), float(hi)) if m > 0 else 0.0
                for m, c, lo, hi in zip(self.mean_s, self.cv, self.min_s, self.max_s, strict=True)
            ]
        )


def without_variation(var: ChamberRandomness) -> ChamberRandomness:
    """The same chambers at their mean process times, never cleaned, failed or limited (for timing motion)."""
    K = len(var.mean_s)
    return ChamberRandomness(
        mean_s=var.mean_s,
        cv=np.zeros(K),
        min_s=np.zeros(K),
        max_s=np.full(K, math.inf),
        clean_every=np.zeros(K, dtype=np.int64),
        clean_time_s=np.zeros(K),
        max_wait_s=np.full(K, math.inf),
        mtbf_s=np.full(K, math.inf),
        mttr_s=np.zeros(K),
        scrap_on_fault=np.zeros(K, dtype=bool),
    )


def chamber_randomness(recipe: Recipe) -> ChamberRandomness:
    """The recipe's per-chamber variation, cleaning, residency and fault parameters as arrays."""
    cs = recipe.chambers

    def arr(f, default: float) -> np.ndarray:
        return np.array([float(f(c)) if c.role is Role.process and f(c) is not None else default for c in cs])

    return ChamberRandomness(
        mean_s=arr(lambda c: c.process_time_s, 0.0),
        cv=arr(lambda c: c.process_time_cv, 0.0),
        min_s=arr(lambda c: c.process_time_min_s, 0.0),
        max_s=arr(lambda c: c.process_time_max_s, math.inf),
        clean_every=arr(lambda c: c.clean_every, 0.0).astype(np.int64),
        clean_time_s=arr(lambda c: c.clean_time_s, 0.0),
        max_wait_s=arr(lambda c: c.max_wait_s, math.inf),
        mtbf_s=arr(lambda c: None if c.mtbf_h is None else c.mtbf_h * 3600.0, math.inf),
        mttr_s=arr(lambda c: None if c.mttr_min is None else c.mttr_min * 60.0, 0.0),
        scrap_on_fault=np.array([c.role is Role.process and c.on_fault == "scrap" for c in cs]),
    )


def has_random_draws(var: ChamberRandomness, line) -> bool:
    """Whether a cell with these chamber parameters and this ``line`` draws at random: process-time variation,
    faults or input jitter (cleaning runs on a count, residency on a clock: neither draws)."""
    return bool(var.varies or var.fails or line.input_jitter_s > 0)


def stream_key(seed: int, cell: int, purpose: int | None = None, chamber: int | None = None) -> tuple[int, ...]:
    """The seed of a cell's stream: (seed, cell) for its arrivals, (seed, cell, purpose, chamber) for a chamber's."""
    return (seed, cell) if purpose is None else (seed, cell, purpose, chamber)


def stream(seed: int, cell: int, purpose: int | None = None, chamber: int | None = None) -> np.random.Generator:
    """A cell's stream, seeded (:func:`stream_key`)."""
    return np.random.default_rng(stream_key(seed, cell, purpose, chamber))


class UnseededStream:
    """A stream not yet drawn from: its seed only, made a generator when something first draws from it.

    Why: seeding a numpy Generator costs about 15 µs, and a cell of 65,536 rows (the schedule search's) with
    process-time variation and faults holds 2 K streams per row, most of which never draw. Immutable, so the
    copies of a row share it.
    """

    __slots__ = ("key",)

    def __init__(self, key: tuple[int, ...]) -> None:
        self.key = key


class SavedStream:
    """A random stream's state, made a generator again only when something draws from it.

    Why: a beam search copies every candidate cell's streams at every step but draws from few of them.
    Copying a numpy Generator costs about 20 µs (it is seeded, then given the state); this snapshot is
    immutable, so the copies share one object for free.
    """

    __slots__ = ("state",)

    def __init__(self, state: dict) -> None:
        self.state = state


def saved(r: np.random.Generator | SavedStream | UnseededStream) -> SavedStream | UnseededStream:
    """The stream's snapshot (itself if it is one, or if it has not drawn yet)."""
    return r if isinstance(r, SavedStream | UnseededStream) else SavedStream(r.bit_generator.state)


def drawable(streams: list, i: int) -> np.random.Generator:
    """``streams[i]`` as a generator, seeding it or restoring it in place if it is not one yet."""
    r = streams[i]
    if isinstance(r, UnseededStream):
        r = streams[i] = np.random.default_rng(r.key)
    elif isinstance(r, SavedStream):
        bits = getattr(np.random, r.state["bit_generator"])(0)
        bits.state = r.state
        r = streams[i] = np.random.Generator(bits)
    return r


def draw_process_time_s(rng: np.random.Generator, mean_s: float, cv: float, lo: float, hi: float) -> float:
    """One process time: gamma with mean ``mean_s`` and coefficient of variation ``cv``, clipped to [lo, hi]."""
    if cv <= 0:
        return mean_s
    shape = 1.0 / (cv * cv)
    return float(min(max(rng.gamma(shape, mean_s / shape), lo), hi))


def clipped_gamma_mean(mean_s: float, cv: float, lo: float = 0.0, hi: float = math.inf) -> float:
    """E[min(max(X, lo), hi)] for X gamma with mean ``mean_s`` and CV ``cv`` (numerical quadrature).

    Exact enough for a ceiling (relative error below 1e-6 on the shipped layouts): the pdf is
    integrated on a fine grid out to 40 standard deviations.
    """
    if cv <= 0:
        return min(max(mean_s, lo), hi)
    k = 1.0 / (cv * cv)
    theta = mean_s / k
    top = mean_s * (1.0 + 40.0 * cv) + 10.0 * theta
    x = np.linspace(0.0, top, 400_001)[1:]
    log_pdf = (k - 1.0) * np.log(x) - x / theta - math.lgamma(k) - k * math.log(theta)
    pdf = np.exp(log_pdf)
    dx = x[1] - x[0]
    mass = float(pdf.sum() * dx)
    return float((np.clip(x, lo, hi) * pdf).sum() * dx / mass)
