"""Cage a model, pose the cage by hand, and deform the model with it.

Loads a mesh with trimesh, makes a verified cage of 100 vertices, binds the model to it with
Green coordinates, poses the cage by rotating the vertices above a plane (the upper third of
the model, 35 degrees about the x axis through the plane), deforms the model, and writes the
rest cage, the posed cage and the posed model:

    python python/examples/pose.py                       # models/armadillo.obj into .
    python python/examples/pose.py MODEL --out DIR --vertices 100
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import trimesh

import obbcage

ROOT = Path(__file__).resolve().parents[2]


def rotate_above(points: np.ndarray, height: float, degrees: float) -> np.ndarray:
    """The points above y = height rotated about the x axis through that plane."""
    a = np.radians(degrees)
    rotation = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    pivot = np.array([0.0, height, points[:, 2].mean()])
    out = points.copy()
    above = points[:, 1] > height
    out[above] = (points[above] - pivot) @ rotation.T + pivot
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", nargs="?", default=ROOT / "models" / "armadillo.obj")
    parser.add_argument("--out", type=Path, default=Path("."))
    parser.add_argument("--vertices", type=int, default=100)
    args = parser.parse_args()

    mesh = trimesh.load(args.model, process=False, force="mesh")
    assert isinstance(mesh, trimesh.Trimesh), f"{args.model}: not one triangle mesh"
    cage = obbcage.generate(mesh.vertices, mesh.faces, max_vertices=args.vertices)
    print(f"cage: {len(cage.vertices)} vertices, volume ratio "
          f"{cage.report['metrics']['volume_ratio']:.3f}")
    weights = obbcage.bind(mesh.vertices, cage.vertices, cage.faces, faces=mesh.faces)

    lo, hi = mesh.vertices[:, 1].min(), mesh.vertices[:, 1].max()
    posed_cage = rotate_above(cage.vertices, lo + 2 / 3 * (hi - lo), 35.0)
    posed = weights.apply(posed_cage)

    args.out.mkdir(parents=True, exist_ok=True)
    cage.write(args.out / "cage.obj")
    obbcage.write_mesh(args.out / "posed.cage.obj", posed_cage, cage.faces)
    trimesh.Trimesh(posed, mesh.faces, process=False).export(args.out / "posed.obj")
    moved = np.linalg.norm(posed - mesh.vertices, axis=1) > 1e-9
    print(f"posed: {moved.sum()} of {len(posed)} model vertices moved; wrote "
          f"{args.out / 'cage.obj'}, {args.out / 'posed.cage.obj'}, {args.out / 'posed.obj'}")


if __name__ == "__main__":
    main()
