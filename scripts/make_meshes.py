"""Write the visual meshes of ``assets/`` (OBJ) from a few solids, so that they can be regenerated.

The meshes are visual only: every asset model gives them ``contype="0" conaffinity="0"`` and no mass
(``density="0"``), so the physics does not depend on them. Parts that the recipe sizes (stage
pedestals, chamber housings, fork tines, the inline track) are drawn at unit size along the axes the
compiler scales through the mesh's ``scale``; the others are drawn at their size in metres.

Usage: python scripts/make_meshes.py [--check]   (--check: exit 1 if a file on disk differs)
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
Vec = tuple[float, float, float]


class Solid:
    """Vertices and triangles; parts added with an offset into one mesh."""

    def __init__(self) -> None:
        self.v: list[Vec] = []
        self.f: list[tuple[int, int, int]] = []

    def add(self, verts: list[Vec], faces: list[tuple[int, ...]]) -> Solid:
        base = len(self.v)
        self.v += verts
        for face in faces:  # fan-triangulate quads and polygons, counter-clockwise seen from outside
            for i in range(1, len(face) - 1):
                self.f.append((base + face[0], base + face[i], base + face[i + 1]))
        return self

    def box(self, lo: Vec, hi: Vec) -> Solid:
        (x0, y0, z0), (x1, y1, z1) = lo, hi
        v = [(x, y, z) for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)]
        faces = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
        return self.add(v, faces)

    def frustum(self, lo: Vec, hi: Vec, top_inset: Vec) -> Solid:
        """A box whose top face is ``top_inset`` (x, y) smaller on each side: a chamfered block or a taper."""
        (x0, y0, z0), (x1, y1, z1) = lo, hi
        ix, iy, _ = top_inset
        bottom = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0)]
        top = [(x0 + ix, y0 + iy, z1), (x1 - ix, y0 + iy, z1), (x1 - ix, y1 - iy, z1), (x0 + ix, y1 - iy, z1)]
        faces = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
        return self.add(bottom + top, faces)

    def lathe(self, profile: list[tuple[float, float]], segments: int = 40, center: Vec = (0, 0, 0)) -> Solid:
        """Revolve a (radius, z) profile from bottom to top about the z axis, closed by flat caps."""
        cx, cy, cz = center
        v: list[Vec] = []
        for r, z in profile:
            for s in range(segments):
                a = 2 * math.pi * s / segments
                v.append((cx + r * math.cos(a), cy + r * math.sin(a), cz + z))
        faces: list[tuple[int, ...]] = []
        for ring in range(len(profile) - 1):
            for s in range(segments):
                a, b = ring * segments + s, ring * segments + (s + 1) % segments
                faces.append((a, b, b + segments, a + segments))
        faces.append(tuple(range(segments - 1, -1, -1)))
        top = (len(profile) - 1) * segments
        faces.append(tuple(range(top, top + segments)))
        return self.add(v, faces)

    def obj(self, title: str) -> str:
        lines = [f"# {title}", "# written by scripts/make_meshes.py; edit the script, not this file"]
        lines += [f"v {x:.5f} {y:.5f} {z:.5f}".replace("-0.00000", "0.00000") for x, y, z in self.v]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in self.f]
        return "\n".join(lines) + "\n"


def shipped() -> dict[str, tuple[str, Solid]]:
    """The shipped robots' and chambers' meshes: file name -> (what it is, solid)."""
    m: dict[str, tuple[str, Solid]] = {}
    # Robot base: a plinth with a chamfered top, 0.4 m high (TURRET_RADIUS_M + 0.05 wide).
    m["plinth.obj"] = ("robot plinth, metres", Solid().lathe([(0.36, 0), (0.36, 0.34), (0.33, 0.4), (0.3, 0.4)]))
    # Turret column: 0.3 m radius, 0.5 m high, a bearing ring at the bottom and a cap.
    m["turret.obj"] = (
        "turret column, metres",
        Solid().lathe([(0.31, 0), (0.31, 0.05), (0.295, 0.06), (0.295, 0.46), (0.26, 0.5), (0.12, 0.5)]),
    )
    # Hand link (on the lifter): a carrier block at the turret face and a rail to the fork's home.
    link = Solid().frustum((0.18, -0.12, -0.06), (0.42, 0.12, -0.02), (0.02, 0.02, 0))
    link.box((0.42, -0.05, -0.05), (0.62, 0.05, -0.03))
    m["hand_link.obj"] = ("hand link on the lifter, metres", link)
    # Fork tine: unit length along x (the compiler scales x to the tine length), tapered to the tip.
    m["fork_tine.obj"] = (
        "fork tine, unit length along x",
        Solid().frustum((-0.5, -0.03, -0.005), (0.5, 0.03, 0.005), (0.0, 0.008, 0)),
    )
    # Inline carriage: a plate with side skirts; track rail: unit length along x.
    carriage = Solid().frustum((-0.45, -0.45, 0.4), (0.45, 0.45, 0.5), (0.03, 0.03, 0))
    for y in (-0.42, 0.33):
        carriage.box((-0.42, y, 0.05), (0.42, y + 0.09, 0.4))
    m["carriage.obj"] = ("inline carriage, metres", carriage)
    rail = Solid().box((-0.5, -0.25, 0), (0.5, 0.25, 0.02))
    for y in (-0.2, 0.16):
        rail.box((-0.5, y, 0.02), (0.5, y + 0.04, 0.06))
    m["track_rail.obj"] = ("inline track rail, unit length along x", rail)
    # Stage pedestal: unit block, chamfered top (scaled to the stage size and the pins' foot height).
    m["stage_pedestal.obj"] = ("stage pedestal, unit block", Solid().frustum((-0.5, -0.5, 0), (0.5, 0.5, 1), (0.02, 0.02, 0)))
    # Process chamber housing: unit footprint, no roof (the top camera looks in), a slot valve in the
    # wall that faces the robot (-x) at 0.55-0.75 of its height, where the stage top is.
    t = 0.04
    housing = Solid().box((0.5 - t, -0.5, 0), (0.5, 0.5, 1))  # back wall
    housing.box((-0.5, -0.5, 0), (0.5, -0.5 + t, 1)).box((-0.5, 0.5 - t, 0), (0.5, 0.5, 1))  # side walls
    housing.box((-0.5, -0.5 + t, 0), (-0.5 + t, 0.5 - t, 0.55))  # front wall below the slot
    housing.box((-0.5, -0.5 + t, 0.75), (-0.5 + t, 0.5 - t, 1))  # front wall above the slot
    housing.box((-0.5, -0.5 + t, 0.55), (-0.5 + t, -0.42, 0.75)).box((-0.5, 0.42, 0.55), (-0.5 + t, 0.5 - t, 0.75))
    m["chamber_housing.obj"] = ("process chamber housing, unit footprint and height", housing)
    # Loader / unloader port: a cassette frame of four corner posts on a base ring (unit size).
    port = Solid()
    for x in (-0.5, 0.47):
        for y in (-0.5, 0.47):
            port.box((x, y, 0), (x + 0.03, y + 0.03, 1))
    port.box((-0.5, -0.5, 0), (0.5, -0.47, 0.05)).box((-0.5, 0.47, 0), (0.5, 0.5, 0.05))
    port.box((0.47, -0.47, 0), (0.5, 0.47, 0.05))
    m["port_frame.obj"] = ("loader / unloader cassette frame, unit size", port)
    return m


def example() -> dict[str, tuple[str, Solid]]:
    """The third-party-style example robot's meshes (assets/robots/examples/meshes/)."""
    m: dict[str, tuple[str, Solid]] = {}
    m["kestrel_base.obj"] = (
        "Kestrel GT-2 base, metres",
        Solid().lathe([(0.45, 0), (0.45, 0.08), (0.38, 0.12), (0.38, 0.3), (0.34, 0.3)], segments=8),
    )
    m["kestrel_column.obj"] = (
        "Kestrel GT-2 column, metres",
        Solid().lathe([(0.34, 0), (0.34, 0.62), (0.28, 0.7), (0.1, 0.7)], segments=12),
    )
    arm = Solid().box((0.1, -0.08, -0.09), (0.5, 0.08, -0.02))
    arm.frustum((0.5, -0.06, -0.08), (0.78, 0.06, -0.03), (0.0, 0.02, 0))
    m["kestrel_arm.obj"] = ("Kestrel GT-2 arm link, metres", arm)
    return m


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="compare with the files on disk instead of writing")
    a = p.parse_args()
    stale = []
    for folder, meshes in ((ROOT / "assets" / "meshes", shipped()), (ROOT / "assets/robots/examples/meshes", example())):
        folder.mkdir(parents=True, exist_ok=True)
        for name, (title, solid) in meshes.items():
            path, text = folder / name, solid.obj(title)
            if a.check:
                if not path.exists() or path.read_text() != text:
                    stale.append(str(path.relative_to(ROOT)))
            else:
                path.write_text(text)
                print(f"{path.relative_to(ROOT)}: {len(solid.v)} vertices, {len(solid.f)} triangles")
    if stale:
        print("out of date (run python scripts/make_meshes.py):", ", ".join(stale), file=sys.stderr)
    return 1 if stale else 0


if __name__ == "__main__":
    raise SystemExit(main())
