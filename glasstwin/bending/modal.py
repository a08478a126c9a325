"""The bending model a run carries: each support's rest, its lowest modes, and what a hand-over leaves ringing.

A physics run moves a rigid plate (contact, grip, slip); with ``glass.model: bending`` each sheet also carries
the deflection of its lowest bending modes about its rest on the support it lies on (the fork's pads or a
stage's pins), from :class:`~glasstwin.bending.plate.PlateGrid` on the grids ``glasstwin sag`` uses
(:func:`~glasstwin.bending.on_supports.grid_for`), so the run and ``glasstwin sag`` report the same rest.

For each support this module keeps the rest's largest sag and its stress field, and for each of the
:data:`MODES` lowest modes (unit modal mass about that rest) its frequency, its largest deflection per unit
modal coordinate, its bending stress field per unit coordinate, and its participation in a vertical
acceleration of the supports, ``participation = sum of m_j phi_j``. A mode then obeys
``q'' + 2 zeta omega q' + omega^2 q = -participation a_z`` (``a_z``: the hand's vertical acceleration beyond
gravity, :class:`ModalOscillator`), and the sheet's deflection beyond its rest is ``sum of phi_i q_i``.

**Hand-overs.** A get lifts a sheet from the pins onto the fork and a put sets it back: its rest changes shape,
and what the new rest does not share is left ringing. The sheet leaves the old support with the deflection
``d`` = old rest (levelled on the new supports) - new rest, which projects on the new modes as
``q_i = sum of m_j phi_ij d_j``. The hand-over is not a step: the load passes from one support to the other
while the lift travels through the largest difference of the two rests, ``T = max |d| / lift speed``, and a
ramp of that length leaves at most ``min(1, 2 / (omega T))`` of a step's ringing (the envelope of the
residual of a ramp input, ``|sin(omega T / 2) / (omega T / 2)|``). :func:`bending_model` precomputes these
per station.

**Stress.** At modal coordinates ``q`` the stress at a node is taken as the rest's plus ``sum of |q_i|`` times
each mode's (an upper bound: the fields add where their signs agree), and the sheet breaks where it passes
``glass.strength_mpa``.

Building the model takes a few seconds to a minute per recipe (``gen105``: two grids of 50 x 60 nodes), so it
is cached by the content hash of what it depends on (``$GLASSTWIN_CACHE/bending``).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from glasstwin.bending.about_rest import RestShape, modes_and_reactions
from glasstwin.bending.cassette import NeighbourPushes, neighbour_pushes
from glasstwin.bending.contact import contact_stresses_pa, local_stress_pa_per_n
from glasstwin.bending.on_supports import contact_radius_m, grid_for, sheet_of, supports_of
from glasstwin.bending.plate import PlateGrid, Static
from glasstwin.bending.valve import LipResponse, lip_response
from glasstwin.errors import GlasstwinError
from glasstwin.io import cache_root, load_or_make
from glasstwin.recipe import Recipe

MODES = 6
MODEL_VERSION = 7  # part of the cache key: raise it when what the model computes changes


@dataclass
class SupportModes:
    """The sheet at rest on one support and its lowest modes about that rest (SI units).

    The fields are what the grid's solve gives (and the cache stores); ``sag_m``, ``peak`` (each mode's largest
    ``|phi|`` per unit coordinate), ``gamma`` (its participation ``sum of m phi`` in a vertical acceleration) and
    ``omega`` follow from them.
    """

    name: str
    x_m: list[float]  # the grid's nodes across the sheet
    y_m: list[float]  # and along it
    mass_kg: list[list[float]]  # (nx, ny) each node's share of the sheet's mass
    rest_w_m: list[list[float]]  # (nx, ny) the rest's deflection (up positive)
    rest_stress_pa: list[list[float]]  # (nx, ny)
    freq_hz: list[float]  # (k,)
    mode_w: list[list[list[float]]]  # (k, nx, ny) each mode's deflection per unit coordinate (unit modal mass)
    mode_stress_pa: list[list[list[float]]]  # (k, nx, ny) bending stress per unit modal coordinate
    support_ij: list[list[int]]  # (s, 2) the grid nodes of the supports the rest lies on
    rest_reaction_n: list[float]  # (s,) each support's force on the sheet at rest (up positive)
    mode_reaction_n: list[list[float]]  # (k, s) and per unit modal coordinate
    local_pa_per_n: list[float]  # (s,) the contact stress per newton beyond the grid's (glasstwin.bending.contact)

    def __post_init__(self) -> None:
        self._mass = np.asarray(self.mass_kg)
        self._rest = np.asarray(self.rest_stress_pa)
        self._modes = np.asarray(self.mode_stress_pa)
        self._rest_w = np.asarray(self.rest_w_m)
        self._mode_w = np.asarray(self.mode_w)
        self.sag_m = max(0.0, -float(self._rest_w.min()))
        self.shape = RestShape(np.asarray(self.x_m), np.asarray(self.y_m), self._rest_w)
        self.omega = 2 * np.pi * np.asarray(self.freq_hz)
        self.peak = np.abs(self._mode_w).max(axis=(1, 2))
        self.gamma = (self._mass * self._mode_w).sum(axis=(1, 2))
        self._support = np.asarray(self.support_ij, dtype=int).reshape(-1, 2)
        self._rest_r = np.asarray(self.rest_reaction_n)
        self._mode_r = np.abs(np.asarray(self.mode_reaction_n)).reshape(len(self.freq_hz), -1)
        self._local = np.asarray(self.local_pa_per_n)

    @property
    def rest_stress_max_pa(self) -> float:
        return float(self._rest.max())

    def deflection_m(self, q: np.ndarray) -> float:
        """The largest deflection beyond the rest at modal coordinates ``q`` (an upper bound: the peaks add)."""
        return float(np.abs(q) @ self.peak)

    def stress_field_pa(self, q: np.ndarray) -> np.ndarray:
        """(nx, ny) the stress at modal coordinates ``q``: the rest's plus ``|q_i|`` times each mode's."""
        return self._rest + np.tensordot(np.abs(q), self._modes, axes=1)

    def shape_m(self, q: np.ndarray) -> np.ndarray:
        """(nx, ny) the sheet's deflection at modal coordinates ``q``: the rest plus the modes."""
        return self._rest_w + np.tensordot(q, self._mode_w, axes=1)

    def stress(self, q: np.ndarray, field: np.ndarray | None = None) -> tuple[float, tuple[float, float]]:
        """The largest stress (Pa) at modal coordinates ``q`` and where it is ((across, along) m from the centre);
        ``field``: :meth:`stress_field_pa` at ``q``, if computed already."""
        field = self.stress_field_pa(q) if field is None else field
        i, j = np.unravel_index(int(np.argmax(field)), field.shape)
        return float(field[i, j]), (self.x_m[i], self.y_m[j])

    def support_forces_n(self, q: np.ndarray) -> np.ndarray:
        """(s,) each support's largest push on the sheet at modal coordinates ``q`` (an upper bound: the rest's plus
        ``|q_i|`` times each mode's ``|reaction|``)."""
        return self._rest_r + np.abs(q) @ self._mode_r

    def contact_stress(self, q: np.ndarray, field: np.ndarray | None = None) -> tuple[float, tuple[float, float], float]:
        """The largest contact stress over the supports at modal coordinates ``q`` (Pa), where it is ((across, along)
        m from the centre) and that support's force (N): the stress field's at the node (``field``, if computed
        already) plus the point load's below the grid's reach (:mod:`glasstwin.bending.contact`)."""
        if not len(self._support):
            return 0.0, (0.0, 0.0), 0.0
        force = np.maximum(self.support_forces_n(q), 0.0)
        field = self.stress_field_pa(q) if field is None else field
        stress = contact_stresses_pa(field[self._support[:, 0], self._support[:, 1]], self._local, force)
        s = int(np.argmax(stress))
        i, j = self._support[s]
        return float(stress[s]), (self.x_m[i], self.y_m[j]), float(force[s])


@dataclass
class HandOver:
    """What a hand-over at one station leaves ringing on the support the sheet goes to."""

    q: list[float]  # modal coordinates on the new support (m of unit modal mass), velocities 0
    ramp_s: float  # how long the load takes to pass: max |d| over the lift speed
    difference_m: float  # max |d|, the largest difference between the two rests


@dataclass
class BendingModel:
    """A recipe's sheet on its fork and on each station's pins, and the hand-overs between them."""

    fork: SupportModes
    stages: dict[str, SupportModes]  # by pin layout (the names ``glasstwin sag`` gives)
    station_stage: list[str]  # each station's pin layout
    get: list[HandOver]  # per station: from its pins onto the fork
    put: list[HandOver]  # per station: from the fork onto its pins
    lip: LipResponse  # the sheet on its fork against a slot valve's lip (glasstwin.bending.valve)
    neighbours: dict[str, NeighbourPushes]  # by pin layout: against a cassette's neighbours (glasstwin.bending.cassette)
    damping_ratio: float
    settle_m: float
    strength_pa: float

    def stage(self, k: int) -> SupportModes:
        return self.stages[self.station_stage[k]]

    def to_json(self) -> str:
        return json.dumps({"version": MODEL_VERSION, **asdict(self)})

    @classmethod
    def from_json(cls, text: str) -> BendingModel:
        d = json.loads(text)
        if d.pop("version") != MODEL_VERSION:
            raise ValueError("bending model of another version")
        return cls(
            fork=SupportModes(**d["fork"]),
            stages={k: SupportModes(**v) for k, v in d["stages"].items()},
            station_stage=d["station_stage"],
            get=[HandOver(**h) for h in d["get"]],
            put=[HandOver(**h) for h in d["put"]],
            lip=LipResponse(**d["lip"]),
            neighbours={k: NeighbourPushes(**v) for k, v in d["neighbours"].items()},
            damping_ratio=d["damping_ratio"],
            settle_m=d["settle_m"],
            strength_pa=d["strength_pa"],
        )


class ModalOscillator:
    """The modes of one support as damped oscillators, advanced exactly over substeps of a constant acceleration.

    ``x' = A x + b a_z`` per mode, ``x = (q, q')``, ``A = [[0, 1], [-omega^2, -2 zeta omega]]``,
    ``b = (0, -participation)``; over a substep ``dt`` with ``a_z`` held, ``x <- Phi x + Gamma a_z`` with
    ``Phi = exp(A dt)`` and ``Gamma = A^-1 (Phi - I) b`` (zero-order hold).
    """

    def __init__(self, modes: SupportModes, damping_ratio: float, dt: float) -> None:
        w, z = modes.omega, damping_ratio
        self.modes, self.dt = modes, dt
        wd = w * math.sqrt(1.0 - z * z)
        e = np.exp(-z * w * dt)
        c, s = np.cos(wd * dt), np.sin(wd * dt)
        # exp(A dt) of an underdamped oscillator, per mode.
        self.phi = np.empty((len(w), 2, 2))
        self.phi[:, 0, 0] = e * (c + z * w / wd * s)
        self.phi[:, 0, 1] = e * s / wd
        self.phi[:, 1, 0] = -e * w * w / wd * s
        self.phi[:, 1, 1] = e * (c - z * w / wd * s)
        # Gamma = A^-1 (Phi - I) b with A^-1 = [[-2 z / w, -1 / w^2], [1, 0]].
        d0, d1 = self.phi[:, 0, 1], self.phi[:, 1, 1] - 1.0  # (Phi - I) b / b1: the second column
        b1 = -modes.gamma
        self.gain = np.stack([(-2 * z / w * d0 - d1 / (w * w)) * b1, d0 * b1], axis=1)
        self.decay_per_s = z * w

    def run(self, x: np.ndarray, accel_m_s2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``x`` (k, 2) after the substeps of ``accel_m_s2`` (in place), and each mode's largest ``|q|`` on the way
        (in free decay its envelope at the start, which bounds it)."""
        qmax = np.hypot(x[:, 0], x[:, 1] / self.modes.omega)
        if not np.any(np.abs(accel_m_s2) > 1e-9):
            x[:] = np.einsum("kij,kj->ki", np.linalg.matrix_power(self.phi, len(accel_m_s2)), x)
            return x, qmax
        qmax = np.abs(x[:, 0])
        phi, gain = self.phi, self.gain
        for a in accel_m_s2:
            q = phi[:, 0, 0] * x[:, 0] + phi[:, 0, 1] * x[:, 1] + gain[:, 0] * a
            x[:, 1] = phi[:, 1, 0] * x[:, 0] + phi[:, 1, 1] * x[:, 1] + gain[:, 1] * a
            x[:, 0] = q
            np.maximum(qmax, np.abs(q), out=qmax)
        return x, qmax

    def envelope_m(self, x: np.ndarray) -> float:
        """The ringing's amplitude (its envelope: displacement and velocity together, the peaks added)."""
        return float(np.hypot(x[:, 0], x[:, 1] / self.modes.omega) @ self.modes.peak)

    def settle_time_s(self, x: np.ndarray, below_m: float) -> float:
        """How long free decay takes to bring the envelope below ``below_m`` (0 if it is already)."""
        amp = self.envelope_m(x)
        if amp <= below_m:
            return 0.0
        return math.log(amp / below_m) / float(self.decay_per_s.min())


def _support_modes(name: str, grid: PlateGrid, rest: Static, contact_radius_m: float) -> SupportModes:
    freqs, shapes, reactions = modes_and_reactions(grid, rest, k=MODES)
    nodes = np.argwhere(rest.supported)
    n = grid.nx * grid.ny
    stress = []
    for phi in shapes:
        q = np.zeros(3 * n)
        q[2 * n :] = phi.ravel()
        stress.append(grid.surface_stress_pa(q, membrane=False).tolist())
    return SupportModes(
        name=name,
        x_m=grid.x_m.tolist(),
        y_m=grid.y_m.tolist(),
        mass_kg=grid.mass_kg.reshape(grid.nx, grid.ny).tolist(),
        rest_w_m=rest.w_m.tolist(),
        rest_stress_pa=rest.stress_pa.tolist(),
        freq_hz=[float(f) for f in freqs],
        mode_w=shapes.tolist(),
        mode_stress_pa=stress,
        support_ij=nodes.tolist(),
        rest_reaction_n=[float(rest.reaction_n[i, j]) for i, j in nodes],
        mode_reaction_n=[[float(r[i, j]) for i, j in nodes] for r in reactions],
        local_pa_per_n=[local_stress_pa_per_n(grid, int(i), int(j), contact_radius_m) for i, j in nodes],
    )


def _hand_over(old: SupportModes, new: SupportModes, new_places, lift_speed_m_s: float) -> HandOver:
    """The ringing a hand-over from ``old`` onto ``new`` leaves (module docstring)."""
    carried = old.shape.on(new.shape)
    places = np.asarray(new_places)
    level = float(np.mean(old.shape.at(places[:, 0], places[:, 1])))  # the old rest where the new supports meet it
    d = carried - level - new._rest_w
    diff = float(np.abs(d).max())
    ramp_s = diff / lift_speed_m_s
    steps = (new._mass * new._mode_w * d).sum(axis=(1, 2))  # the projection on each mode (unit modal mass)
    scale = np.minimum(1.0, 2.0 / (new.omega * ramp_s)) if ramp_s > 0 else np.ones_like(steps)
    return HandOver(q=(steps * scale).tolist(), ramp_s=ramp_s, difference_m=diff)


def build_bending_model(recipe: Recipe) -> BendingModel:
    """The model of :mod:`this module <glasstwin.bending.modal>` for ``recipe`` (seconds to a minute; see
    :func:`bending_model` for the cached one)."""
    sheet = sheet_of(recipe)
    places = supports_of(recipe)
    lift_speed = recipe.robot.lift_speed_mm_s * 1e-3
    built, solved = {}, {}
    for name, p in places.items():
        try:
            grid = grid_for(sheet, p)
            rest = grid.static(resting=grid.points(p))
            built[name], solved[name] = _support_modes(name, grid, rest, contact_radius_m(name)), (grid, rest)
        except ArithmeticError:
            w, length = recipe.glass.size_mm
            raise GlasstwinError(
                f"glass: a {w:g} x {length:g} x {recipe.glass.thickness_mm:g} mm sheet finds no rest on the {name}'s "
                f"{len(p)} supports (it would hang further than a plate can model): give it more tines and pads "
                "(robot.tines, robot.pads_per_tine) or pins (chambers[].pins), or glass.model: rigid"
            ) from None
    fork = built.pop("fork")
    lip = lip_response(*solved["fork"])
    neighbours = {name: neighbour_pushes(*solved["fork"], *solved[name]) for name in built}
    names = [c.name for c in recipe.chambers]
    station_stage = []
    for c in names:
        station_stage.append(next(name for name in built if c in name.removeprefix("stage ").split(", ")))
    get, put = [], []
    for stage_name in station_stage:
        stage = built[stage_name]
        get.append(_hand_over(stage, fork, places["fork"], lift_speed))
        put.append(_hand_over(fork, stage, places[stage_name], lift_speed))
    g = recipe.glass
    return BendingModel(
        fork=fork,
        stages=built,
        station_stage=station_stage,
        get=get,
        put=put,
        lip=lip,
        neighbours=neighbours,
        damping_ratio=g.damping_ratio,
        settle_m=g.settle_mm * 1e-3,
        strength_pa=g.strength_mpa * 1e6,
    )


def model_hash(recipe: Recipe) -> str:
    """Content hash of what the modes and hand-overs depend on: the sheet, its supports, the lift speed and this code's
    version (the damping, the settle amplitude and the strength are the recipe's, read at every load)."""
    key = {
        "version": MODEL_VERSION,
        "sheet": asdict(sheet_of(recipe)),
        "supports": supports_of(recipe),
        "stations": [c.name for c in recipe.chambers],
        "lift_speed_mm_s": recipe.robot.lift_speed_mm_s,
        "modes": MODES,
    }
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]


def bending_model(recipe: Recipe) -> BendingModel | None:
    """The recipe's bending model (None where ``glass.model`` is ``rigid``), from the cache or built once."""
    return cached_bending_model(recipe) if recipe.glass.model == "bending" else None


def cached_bending_model(recipe: Recipe) -> BendingModel:
    """The recipe's bending model whatever ``glass.model`` says, from ``$GLASSTWIN_CACHE/bending`` or built once."""
    path = cache_root() / "bending" / f"{model_hash(recipe)}.json"
    model = load_or_make(path, BendingModel.from_json, lambda: build_bending_model(recipe), BendingModel.to_json)
    g = recipe.glass
    return replace(model, damping_ratio=g.damping_ratio, settle_m=g.settle_mm * 1e-3, strength_pa=g.strength_mpa * 1e6)


def slot_warnings(recipe: Recipe) -> list[str]:
    """One line per station whose slot valve the sheet's rest on the fork does not fit (whatever ``glass.model``:
    the sheet sags whether or not a run follows it): the valve's opening is centred on the plane the sheet is
    carried in, so the sag must stay within half of ``slot_mm`` (ringing needs more)."""
    slotted = [c for c in recipe.chambers if c.slot_mm is not None]
    if not slotted:
        return []
    # Linear plate theory first (one solve): stretching only stiffens a sheet on its supports, so where even the
    # linear sag fits every valve, the sheet's does (on gen85's fork 14.0 mm against its 12.5).
    fork = supports_of(recipe)["fork"]
    grid = grid_for(sheet_of(recipe), fork)
    linear_mm = 1e3 * grid.static(resting=grid.points(fork), membrane=False).max_sag_m
    if linear_mm <= min(c.slot_mm for c in slotted) / 2:
        return []
    try:
        sag_mm = 1e3 * cached_bending_model(recipe).fork.sag_m
    except GlasstwinError as exc:
        return [f"{exc}; so its fit through the slot valves cannot be checked"]
    return [
        f"chambers.{c.name}.slot_mm = {c.slot_mm:g} leaves {c.slot_mm / 2:g} mm under the plane the sheet is carried in, "
        f"and it sags {sag_mm:.1f} mm on the fork (glasstwin sag): it would touch the valve"
        for c in slotted
        if sag_mm > c.slot_mm / 2
    ]
