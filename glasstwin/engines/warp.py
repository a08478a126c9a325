"""The physics engine on MuJoCo Warp: the same compiled MJCF, N cells as N worlds, on a GPU (or Warp's CPU device).

:class:`WarpCell` *is* :class:`~glasstwin.engines.physics.PhysicsCell` (the same motion
planning, grip, loss detection, event log and rules); only the simulator under it changes. The
physics engine talks to ``mujoco.batch.Batch`` through a handful of calls (``bind``, ``expand``,
``reset``, ``forward``, ``rollout``, ``warning``, ``error``), and :class:`WarpBatch` gives those
calls on ``mujoco_warp``. Nothing else in the project knows which simulator runs.

What differs from CPU MuJoCo, and how it is handled (docs/scale.md lists the same):

* ``mujoco_warp.put_model`` rejects the disabled-autoreset flag the scene sets (a diverged cell must
  be reported, not silently reset). Warp never resets a world by itself, so the flag is cleared on a
  copy of the model and divergence is checked explicitly after every substep: a non-finite or
  huge (> ``mujoco.mjMAXVAL``) position, velocity or acceleration raises the same warning counter
  (``mjWARN_BADQPOS``, ``mjWARN_BADQVEL``, ``mjWARN_BADQACC``) CPU MuJoCo would, and a contact or
  constraint overflow (Warp's fixed buffers, ``nconmax``/``njmax``) raises ``mjWARN_CONTACTFULL`` or
  ``mjWARN_CNSTRFULL``. The physics engine turns any of them into a ``divergence`` event.
* Warp steps every world at once; ``rollout(ids=...)`` of a subset steps them all and keeps the
  results of ``ids`` only (the others are put back from the host copy at the next call).
* Warp computes in float32. Simulation time is kept in float64 here (a float32 clock at one hour
  resolves only about 0.2 ms, which would move events off the substep grid); positions agree with
  the CPU engine to micrometres.
* Sleeping is off on the Warp copy of the model (see ``WarpBatch.__init__``).
* ``model`` fields a cell changes per world (``body_gravcomp`` for parked glass, ``eq_data`` for the
  grip welds) are batched in ``put_model`` and copied to the device before each call.

The host arrays are the truth between calls: the physics engine reads and writes them as it does
``mujoco.batch``'s live views, and every call copies the state to the device, steps, and copies it
back. On a GPU that costs a transfer per chunk of substeps (not per substep: records are gathered
on the device), which suits hundreds to thousands of worlds. A step is a few hundred kernels, so it
is captured once as a graph and replayed (``_capture_step``); on Warp's CPU device that still costs
about 2 ms a step, 16 times CPU MuJoCo, so the CPU device is for agreement tests, not for speed.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from glasstwin.engines.physics import _STATE_FIELDS, STATE, PhysicsCell
from glasstwin.errors import GlasstwinError
from glasstwin.scene.compiler import CompiledScene

WARP_INSTALL_HINT = "pip install 'glasstwin[warp]' (mujoco-warp 4.0.0, which matches mujoco 4.0.1)"
_W = mujoco.mjtWarning
# The per-world model fields a cell writes (PhysicsCell: gravity compensation of parked glass, grip welds).
EXPANDABLE = ("body_gravcomp", "eq_data")
# Outputs the physics engine reads after a call.
OUTPUT_FIELDS = ("xpos", "xquat", "sensordata", "qacc")


def import_warp():
    """``warp`` and ``mujoco_warp``, or a clear error naming the extra to install."""
    try:
        import mujoco_warp
        import warp
    except ImportError as exc:
        raise GlasstwinError(f"engine warp: MuJoCo Warp is not installed ({exc.name}); {WARP_INSTALL_HINT}") from None
    warp.config.quiet = True
    warp.config.log_level = warp.LOG_WARNING  # no "Module ... load" lines on stdout (they would spoil --json)
    return warp, mujoco_warp


def default_device() -> str:
    """``cuda:0`` where Warp sees a GPU, else ``cpu``."""
    wp, _ = import_warp()
    return "cuda:0" if wp.get_cuda_device_count() > 0 else "cpu"


def contact_capacity(m: mujoco.MjModel) -> tuple[int, int]:
    """Contacts and constraint rows to allocate per world (Warp's buffers are fixed; an overflow is a divergence).

    Every glass can touch its stage's pins, a hand's pads and guide pins, and the next glass at once;
    each contact of an elliptic cone takes up to ``condim`` rows, and each weld six.
    """
    nglass = sum(1 for b in range(m.nbody) if m.body(b).name.startswith("glass"))
    ncon = 16 * max(1, nglass) + 32
    rows = ncon * int(max(3, m.geom_condim.max(initial=3))) + 6 * m.neq + m.njnt
    return ncon, rows


class WarpBatch:
    """The part of ``mujoco.batch.Batch`` the physics engine uses, on ``mujoco_warp`` (see the module doc)."""

    def __init__(self, model: mujoco.MjModel, nsim: int, device: str | None = None, graph: bool = True) -> None:
        wp, mjw = import_warp()
        self._wp, self._mjw = wp, mjw
        self.nsim = nsim
        self.device = device or default_device()
        mjm = copy.copy(model)
        mjm.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)  # Warp rejects it and never resets
        # Sleeping off: the engine writes state from the host (a glass placed or parked, a reset, a restore after a
        # grip lets go) that Warp's per-world sleep counters do not see, so a tree could stay asleep while its
        # state changed under it (seen: a divergence at the first substep). Awake, the results are the CPU engine's.
        mjm.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        self._mjm = mjm
        self.dt = float(mjm.opt.timestep)
        self.nstate = mujoco.mj_stateSize(mjm, STATE)
        template = mujoco.MjData(mjm)
        mujoco.mj_resetData(mjm, template)
        mujoco.mj_forward(mjm, template)
        self._template = template
        self._state_fields = []  # (mjData name, size) of the integration state, in mjSTATE_INTEGRATION order
        for spec, name in _STATE_FIELDS:
            size = mujoco.mj_stateSize(mjm, int(getattr(mujoco.mjtState, spec)))
            if size:
                if name == "plugin_state":
                    raise GlasstwinError("engine warp: the scene uses plugins, which MuJoCo Warp does not support")
                self._state_fields.append((name, size))
        ncon, njmax = contact_capacity(mjm)
        try:
            with wp.ScopedDevice(self.device):
                self._m = mjw.put_model(mjm, batch_sizes={f: nsim for f in EXPANDABLE})
                self._d = mjw.put_data(mjm, template, nworld=nsim, nconmax=ncon, njmax=njmax)
            self._m.opt.warn_overflow = 0  # the overflow bits are still set (and checked); no printf onto stdout
        except NotImplementedError as exc:
            raise GlasstwinError(f"engine warp: MuJoCo Warp cannot run this scene: {exc}") from None
        self._graph = self._capture_step() if graph else None
        # Host copies: the state (float64, as mujoco.batch binds it), the outputs, the per-world model fields.
        self._host: dict[str, np.ndarray] = {}
        for name, _ in self._state_fields:
            self._host[name] = np.repeat(np.asarray(getattr(template, name), dtype=np.float64)[None], nsim, axis=0)
        for name in OUTPUT_FIELDS:
            self._host[name] = np.repeat(np.asarray(getattr(template, name), dtype=np.float64)[None], nsim, axis=0)
        self._expanded = {f: np.repeat(np.asarray(getattr(mjm, f), dtype=np.float64)[None], nsim, axis=0) for f in EXPANDABLE}
        self._layout: dict[int, tuple] = {}
        self.warning = np.zeros((nsim, len(_W.__members__) - 1, 2), dtype=np.int64)
        self._bad = {
            "qpos": int(_W.mjWARN_BADQPOS),
            "qvel": int(_W.mjWARN_BADQVEL),
            "qacc": int(_W.mjWARN_BADQACC),
        }

    # -- the Batch calls ---------------------------------------------------------------------
    def bind(self, name: str) -> np.ndarray:
        if name not in self._host:
            raise GlasstwinError(f"engine warp: field '{name}' is not kept on the host (fields: {', '.join(self._host)})")
        return self._host[name]

    def expand(self, name: str) -> np.ndarray:
        if name not in self._expanded:
            raise GlasstwinError(f"engine warp: model field '{name}' is not batched (batched: {', '.join(EXPANDABLE)})")
        return self._expanded[name]

    def error(self, sim: int) -> str:
        return ""

    def reset(self, ids: np.ndarray | None = None) -> None:
        """Each named world back to the model's defaults (its state and outputs); warnings cleared."""
        ids = self._ids(ids)
        for name, arr in self._host.items():
            arr[ids] = np.asarray(getattr(self._template, name), dtype=np.float64)
        self.warning[ids] = 0
        overflow = self._d.overflow.numpy().copy()  # Warp keeps a world's overflow bits until its data is reset
        overflow[ids] = 0
        with self._wp.ScopedDevice(self.device):
            self._wp.copy(self._d.overflow, self._wp.array(overflow, dtype=self._d.overflow.dtype))

    def forward(self, ids: np.ndarray | None = None) -> None:
        ids = self._ids(ids)
        self._upload()
        with self._wp.ScopedDevice(self.device):
            self._mjw.forward(self._m, self._d)
        for name in OUTPUT_FIELDS:
            self._host[name][ids] = self._device_numpy(name)[ids]

    def rollout(
        self,
        nstep: int,
        control: np.ndarray | None = None,
        control_spec: int | None = None,
        record: tuple = (),
        ids: np.ndarray | None = None,
    ) -> dict:
        """Step every world ``nstep`` substeps (controls from ``control`` for ``ids``); the records of ``ids``.

        As ``mujoco.batch``: records are taken after each substep, (n, nstep, ...); a world whose
        state goes bad raises its warning counter at that substep, stops there, and its remaining
        records repeat its last good ones.
        """
        wp = self._wp
        ids = self._ids(ids)
        n = len(ids)
        if control is not None and control_spec != int(mujoco.mjtState.mjSTATE_CTRL):
            raise GlasstwinError("engine warp: rollout controls must be mjSTATE_CTRL")
        fields = [r for r in record if isinstance(r, str)]
        want_state = any(not isinstance(r, str) for r in record)
        rec_names = list(
            dict.fromkeys([*fields, "qpos", "qvel", "qacc", *(name for name, _ in self._state_fields if want_state)])
        )
        rec_names = [r for r in rec_names if r != "time"]
        self._upload()
        t0 = self._host["time"][ids].copy()
        with wp.ScopedDevice(self.device):
            d = self._d
            ctrl = None
            if control is not None:
                hold = np.repeat(self._host["ctrl"][None], nstep, axis=0)  # (nstep, nsim, nu): the others hold
                hold[:, ids] = np.swapaxes(control, 0, 1)
                ctrl = wp.array(hold.astype(np.float32))
            bufs = {name: wp.zeros((nstep, *getattr(d, name).shape), dtype=getattr(d, name).dtype) for name in rec_names}
            overflow = wp.zeros((nstep, self.nsim), dtype=int)
            for k in range(nstep):
                if ctrl is not None:
                    wp.copy(d.ctrl, ctrl[k])
                self._step()
                for name, buf in bufs.items():
                    wp.copy(buf[k], getattr(d, name))
                wp.copy(overflow[k], d.overflow)
            recs = {name: np.swapaxes(buf.numpy()[:, ids], 0, 1).reshape(n, nstep, -1) for name, buf in bufs.items()}
            over = overflow.numpy()[:, ids].T  # (n, nstep)
        time = t0[:, None] + self.dt * np.arange(1, nstep + 1)[None, :]
        recs["time"] = time[:, :, None]
        stop = self._check(ids, recs, over)
        for i in np.flatnonzero(stop < nstep):  # a bad world stops at its last good substep
            last = max(int(stop[i]) - 1, 0)
            for arr in recs.values():
                arr[i, last + 1 :] = arr[i, last]
        self._host["time"][ids] = time[:, -1]
        for name in [n for n, _ in self._state_fields if n != "time"] + list(OUTPUT_FIELDS):
            self._host[name][ids] = self._device_numpy(name)[ids]
        out: dict = {}
        for r in record:
            if isinstance(r, str):
                out[r] = recs[r].reshape(n, nstep, *self._host[r].shape[1:]).astype(np.float64)
            else:
                out[r] = np.concatenate([recs[name].astype(np.float64) for name, _ in self._state_fields], axis=2)
        return out

    # -- helpers -----------------------------------------------------------------------------
    def _capture_step(self):
        """One ``mujoco_warp.step`` captured as a graph (a CUDA graph, or Warp's CPU graph replayed in C++).

        Launching a step's few hundred kernels one by one from Python costs about 40 ms on the CPU
        device; the captured graph replays them in 2 to 4 ms. The first step compiles the kernels
        (cached under ~/.cache/warp); the state it changes is overwritten by the next upload.
        """
        wp, mjw = self._wp, self._mjw
        with wp.ScopedDevice(self.device):
            mjw.step(self._m, self._d)
            wp.synchronize()
            try:
                with wp.ScopedCapture() as cap:
                    mjw.step(self._m, self._d)
            except (RuntimeError, NotImplementedError):
                return None  # replay kernel by kernel: slower, the same results
            return cap.graph

    def _step(self) -> None:
        if self._graph is not None:
            self._wp.capture_launch(self._graph)
        else:
            self._mjw.step(self._m, self._d)

    def _ids(self, ids: np.ndarray | None) -> np.ndarray:
        return np.arange(self.nsim) if ids is None else np.asarray(ids, dtype=np.int64)

    def _device_numpy(self, name: str) -> np.ndarray:
        arr = getattr(self._d, name).numpy()
        return arr.reshape(self.nsim, *self._host[name].shape[1:])

    def _upload(self) -> None:
        """The host state and per-world model fields onto the device, for every world."""
        wp = self._wp
        with wp.ScopedDevice(self.device):
            for name, _ in self._state_fields:
                if name != "time":
                    self._assign(getattr(self._d, name), self._host[name])
            for name, values in self._expanded.items():
                self._assign(getattr(self._m, name), values)

    def _assign(self, dst, values: np.ndarray) -> None:
        """Copy host values (float64) into a device array of any Warp dtype (float32 vectors, bool)."""
        wp = self._wp
        key = id(dst)
        if key not in self._layout:
            like = dst.numpy()  # once per array: its numpy shape and dtype (vectors unrolled)
            self._layout[key] = (like.shape, like.dtype)
        shape, dtype = self._layout[key]
        src = values.reshape(shape)
        src = src != 0.0 if dtype == np.bool_ else src.astype(dtype)
        wp.copy(dst, wp.array(src, dtype=dst.dtype))

    def _check(self, ids: np.ndarray, recs: dict, over: np.ndarray) -> np.ndarray:
        """The first bad substep of each world of ``ids`` (``nstep`` where none), raising its warning counters."""
        nstep = over.shape[1]
        stop = np.full(len(ids), nstep)
        for name, w in self._bad.items():
            v = recs[name]
            bad = ~np.isfinite(v).all(axis=2) | (np.abs(np.nan_to_num(v, nan=0.0)) > mujoco.mjMAXVAL).any(axis=2)
            stop = self._flag(ids, bad, w, stop)
        from mujoco_warp import OverflowType

        nefc = (over & int(OverflowType.NEFC)) != 0
        stop = self._flag(ids, nefc, int(_W.mjWARN_CNSTRFULL), stop)
        contacts = (over & ~int(OverflowType.NEFC)) != 0
        return self._flag(ids, contacts, int(_W.mjWARN_CONTACTFULL), stop)

    def _flag(self, ids: np.ndarray, bad: np.ndarray, warning: int, stop: np.ndarray) -> np.ndarray:
        for i in np.flatnonzero(bad.any(axis=1)):
            first = int(np.flatnonzero(bad[i])[0])
            self.warning[ids[i], warning, 0] = first
            self.warning[ids[i], warning, 1] += 1
            stop[i] = min(stop[i], first)
        return stop


class WarpCell(PhysicsCell):
    """The physics engine on MuJoCo Warp: the same cell, rules and detection, N cells as N worlds."""

    engine = "warp"

    def __init__(
        self,
        scene: CompiledScene,
        n_cells: int = 1,
        skip_idle: bool = True,
        log_events: bool = True,
        device: str | None = None,
        graph: bool = True,
    ) -> None:
        self.device, self.graph = device, graph
        super().__init__(scene, n_cells, nthread=0, skip_idle=skip_idle, log_events=log_events)

    def _make_batch(self, model: mujoco.MjModel, n_cells: int, nthread: int) -> WarpBatch:
        return WarpBatch(model, n_cells, device=self.device, graph=self.graph)


def warp_steps_per_s(scene: CompiledScene, nworld: int, nstep: int, device: str | None = None) -> float:
    """Worlds x substeps per second of ``mujoco_warp.step`` on the scene at rest (the benchmark's figure)."""
    import time

    wp, mjw = import_warp()
    b = WarpBatch(scene.model, nworld, device=device)
    with wp.ScopedDevice(b.device):
        mjw.step(b._m, b._d)  # compile and warm up
        wp.synchronize()
        graph = None
        if wp.get_device(b.device).is_cuda:
            with wp.ScopedCapture() as cap:
                mjw.step(b._m, b._d)
            graph = cap.graph
        t = time.perf_counter()
        for _ in range(nstep):
            wp.capture_launch(graph) if graph is not None else mjw.step(b._m, b._d)
        wp.synchronize()
        return nworld * nstep / max(time.perf_counter() - t, 1e-9)


__all__ = ["WARP_INSTALL_HINT", "WarpBatch", "WarpCell", "default_device", "import_warp", "warp_steps_per_s"]
