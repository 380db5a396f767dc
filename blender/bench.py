"""Mesh Deform's accuracy and bind time on obbcage's cages, in real Blender (headless):
the table of docs/blender.md.

    target/bpyenv/bin/python blender/bench.py [--zip ZIP] [--repeat 3] [MODEL ...]

For each model (the shipped ones by default), three ways to a bound Mesh Deform:
  plain   obbcage's default cage, bound at Blender's default precision (5): what a user gets
          by binding our cage by hand;
  rule 5  Generate Cage and Bind at precision 5 (the cage one grid cell from the model);
  rule 6  Generate Cage and Bind at precision 6, the extension's default.
The last column says which of 5 and 6 the automatic precision (0, the default) takes. Each is
moved by the tests' similarity (0.7 rad about z, scale 1.3, a shift), and the table
gives the fraction of model vertices within 1e-3 of the diagonal of the exact image, the
cage's vertices and volume ratio, and the bind's median time over --repeat binds.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="obbcage-bench-"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "blender" / "tests"))
from test_blender import add_model, move_cage_by_similarity, world_rest  # noqa: E402

MODELS = ["homer.off", "spot.obj", "bunny.off", "fertility.off", "elephant.obj",
          "octopus.off", "horse.off", "armadillo.obj"]


def within(obj: bpy.types.Object, cage: bpy.types.Object, extension: object) -> float:
    """The fraction of the model's vertices within 1e-3 of the diagonal of their image."""
    _, error = move_cage_by_similarity(obj, cage, extension)
    return float(np.mean(error < 1e-3))


def bind_times(extension: object, obj: bpy.types.Object, repeat: int) -> float:
    modifier = obj.modifiers[-1]
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        extension.operators.rebind(bpy.context, obj, modifier)  # type: ignore[attr-defined]
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def run(extension: object, model: str, how: str, repeat: int) -> dict[str, object]:
    import obbcage
    bpy.ops.wm.read_homefile(use_empty=True)
    obj = add_model(model.split(".")[0], ROOT / "models" / model)
    if how == "plain":
        bpy.ops.object.obbcage_generate()
        cage = bpy.data.objects[f"{obj.name}_cage"]
        extension.operators.bind_new(  # type: ignore[attr-defined]
            bpy.context, obj, cage, 5, True)
    else:
        bpy.ops.object.obbcage_generate_bind(precision=int(how.split()[1]))
        cage = bpy.data.objects[f"{obj.name}_cage"]
    cv = np.array([v.co[:] for v in cage.data.vertices])
    cf = np.array([p.vertices[:] for p in cage.data.polygons])
    mv = world_rest(obj)
    mf = np.array([p.vertices[:] for p in obj.data.polygons])
    report = obbcage.check(mv, mf, cv, cf)
    longest = float((mv.max(axis=0) - mv.min(axis=0)).max())
    auto = extension.precision.choose(  # type: ignore[attr-defined]
        extension.operators.volume(mv, mf), longest)  # type: ignore[attr-defined]
    return {"model": model, "how": how, "vertices": len(mv), "cage": len(cv), "auto": auto,
            "precision": obj.modifiers[-1].precision,
            "volume_ratio": report["metrics"]["volume_ratio"],
            "bind": bind_times(extension, obj, repeat), "within": within(obj, cage, extension)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("models", nargs="*", default=MODELS)
    parser.add_argument("--zip", default=str(ROOT / "target" / "blender" /
                                             "obbcage-0.1.0-linux-x64.zip"))
    parser.add_argument("--repeat", type=int, default=3, help="binds per case (median)")
    args = parser.parse_args()
    bpy.ops.extensions.package_install_files(filepath=args.zip, repo="user_default",
                                             enable_on_install=True)
    import importlib
    extension = importlib.import_module("bl_ext.user_default.obbcage")
    print("| model | vertices | how | precision | cage vertices | volume ratio | bind (median) "
          "| within 1e-3 | auto |")
    print("|---|---|---|---|---|---|---|---|---|")
    for model in args.models:
        for how in ("plain", "rule 5", "rule 6"):
            r = run(extension, model, how, args.repeat)
            print(f"| {r['model']} | {r['vertices']} | {r['how']} | {r['precision']} "
                  f"| {r['cage']} | {r['volume_ratio']:.2f} | {r['bind']:.2f} s "
                  f"| {r['within']:.2%} | {r['auto']} |", flush=True)


if __name__ == "__main__":
    main()
