"""How well our collision primitives cover franka_description's FR3 collision meshes.

Reads the binary STL collision meshes of a franka_description v1.0.1 checkout
(``meshes/robot_arms/fr3/collision/link<i>.stl``, ``meshes/robot_ee/franka_hand_white/collision/
hand.stl``), samples points on their surfaces (plus every vertex), and reports per link the
largest distance of a sample outside our primitives (negative = every sample inside, by that
margin) and the volume of the primitives next to the mesh volume.

    git clone --branch 1.0.1 https://github.com/frankarobotics/franka_description
    python tools/fr3_collision_coverage.py franka_description
"""

from __future__ import annotations

import argparse
import struct
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from franka_icem.robot.fr3_description import FR3, Box, Capsule, Cylinder, Link, Primitive, Sphere

Array = NDArray[np.float64]


def read_stl(path: Path) -> Array:
    """Triangles of a binary STL file, (T, 3, 3) [m]."""
    raw = path.read_bytes()
    (count,) = struct.unpack("<I", raw[80:84])
    if len(raw) != 84 + 50 * count:
        raise ValueError(f"{path} is not a binary STL file")
    dtype = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    return np.frombuffer(raw[84:], dtype=dtype, count=count)["v"].astype(np.float64)


def surface_points(tris: Array, n: int, rng: np.random.Generator) -> Array:
    """``n`` points uniform on the surface plus every vertex, (n + V, 3)."""
    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
    idx = rng.choice(len(tris), n, p=area / area.sum())
    uv = rng.random((n, 2))
    flip = uv.sum(axis=1) > 1
    uv[flip] = 1 - uv[flip]
    t = tris[idx]
    pts = t[:, 0] + uv[:, :1] * (t[:, 1] - t[:, 0]) + uv[:, 1:] * (t[:, 2] - t[:, 0])
    return np.vstack([pts, tris.reshape(-1, 3)])


def signed_distance(p: Array, prim: Primitive) -> Array:
    """Signed distance of points ``p`` (N, 3) to a primitive (negative inside)."""
    if isinstance(prim, Capsule | Cylinder):
        a, b = np.asarray(prim.start), np.asarray(prim.end)
        axis = b - a
        length = float(np.linalg.norm(axis))
        if isinstance(prim, Capsule):
            t = np.clip((p - a) @ axis / max(length**2, 1e-18), 0.0, 1.0)
            return np.asarray(np.linalg.norm(p - (a + t[:, None] * axis), axis=1) - prim.radius)
        u = axis / length
        along = (p - a) @ u
        radial = np.linalg.norm((p - a) - np.outer(along, u), axis=1) - prim.radius
        out = np.maximum(-along, along - length)
        both = (radial > 0) & (out > 0)
        return np.where(both, np.hypot(radial, out), np.maximum(radial, out))
    if isinstance(prim, Box):
        q = np.abs(p - np.asarray(prim.center)) - np.asarray(prim.half_size)
        return np.asarray(np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0))
    if isinstance(prim, Sphere):
        return np.asarray(np.linalg.norm(p - np.asarray(prim.center), axis=1) - prim.radius)
    raise TypeError(prim)


def mesh_volume(tris: Array) -> float:
    """Enclosed volume of a closed triangle mesh [m^3]."""
    return float(abs(np.einsum("ij,ij->i", tris[:, 0], np.cross(tris[:, 1], tris[:, 2])).sum()) / 6)


def primitive_volume(prims: tuple[Primitive, ...], pts: Array, rng: np.random.Generator,
                     n: int = 400_000) -> float:
    """Monte-Carlo volume of the union of primitives [m^3]."""
    lo, hi = pts.min(axis=0) - 0.12, pts.max(axis=0) + 0.12
    x = lo + (hi - lo) * rng.random((n, 3))
    inside = np.min(np.stack([signed_distance(x, p) for p in prims]), axis=0) <= 0
    return float(inside.mean() * np.prod(hi - lo))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("franka_description", type=Path, help="franka_description checkout")
    parser.add_argument("--samples", type=int, default=20_000, help="surface samples per mesh")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    args = parser.parse_args()

    root: Path = args.franka_description
    meshes: list[tuple[Link, Path]] = [
        (link, root / "meshes" / "robot_arms" / "fr3" / "collision" / f"link{i}.stl")
        for i, link in enumerate(FR3.links)
    ]
    meshes.append((FR3.hand.hand, root / "meshes/robot_ee/franka_hand_white/collision/hand.stl"))
    rng = np.random.default_rng(args.seed)
    print(f"{'link':12s} {'max outside [mm]':>17s} {'mesh [L]':>9s} {'primitives [L]':>15s}")
    worst = -np.inf
    for link, path in meshes:
        tris = read_stl(path)
        pts = surface_points(tris, args.samples, rng)
        dist = np.min(np.stack([signed_distance(pts, p) for p in link.geometry]), axis=0)
        worst = max(worst, float(dist.max()))
        vol = primitive_volume(link.geometry, pts, rng)
        print(f"{link.name:12s} {dist.max() * 1e3:17.2f} {mesh_volume(tris) * 1e3:9.2f} {vol * 1e3:15.2f}")
    print(f"worst: {worst * 1e3:.2f} mm outside" if worst > 0 else f"all inside by {-worst * 1e3:.2f} mm")


if __name__ == "__main__":
    main()
