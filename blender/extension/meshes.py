"""Blender meshes to and from the arrays obbcage takes, in world space."""

from __future__ import annotations

import bpy
import numpy as np


def world_triangles(obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph,
                    apply_modifiers: bool) -> tuple[np.ndarray, np.ndarray]:
    """The object's surface as world-space vertices (n, 3) float64 and triangles (m, 3) int64:
    its evaluated mesh (modifiers applied) or its own mesh, polygons triangulated as Blender
    draws them."""
    source = obj.evaluated_get(depsgraph) if apply_modifiers else obj
    mesh = source.to_mesh()
    try:
        mesh.calc_loop_triangles()
        co = np.empty(len(mesh.vertices) * 3, dtype=np.float64)
        mesh.vertices.foreach_get("co", co)
        tris = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
        mesh.loop_triangles.foreach_get("vertices", tris)
    finally:
        source.to_mesh_clear()
    m = np.array(obj.matrix_world, dtype=np.float64)
    vertices = co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
    return vertices, tris.reshape(-1, 3)


def evaluated_vertices(obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph) -> np.ndarray:
    """The evaluated mesh's vertices in object space (what a Mesh Deform modifier outputs)."""
    ev = obj.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    try:
        co = np.empty(len(mesh.vertices) * 3, dtype=np.float64)
        mesh.vertices.foreach_get("co", co)
    finally:
        ev.to_mesh_clear()
    return co.reshape(-1, 3)


def new_cage_object(source: bpy.types.Object, vertices: np.ndarray,
                    faces: np.ndarray) -> bpy.types.Object:
    """A wire-drawn object NAME_cage holding the cage (world space, identity transform), in
    every collection that holds `source`. Its vertex order is the cage's."""
    name = f"{source.name}_cage"
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(vertices))
    mesh.vertices.foreach_set("co", np.asarray(vertices, dtype=np.float32).ravel())
    n = len(faces)
    mesh.loops.add(n * 3)
    mesh.loops.foreach_set("vertex_index", np.asarray(faces, dtype=np.int32).ravel())
    mesh.polygons.add(n)
    mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * n, 3, dtype=np.int32))
    mesh.update(calc_edges=True)
    cage = bpy.data.objects.new(name, mesh)
    cage.display_type = "WIRE"
    cage.hide_render = True
    collections = list(source.users_collection) or [bpy.context.scene.collection]
    for collection in collections:
        collection.objects.link(cage)
    return cage
