"""Blender meshes to and from the arrays obbcage takes, in world space."""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterable, Iterator

import bpy
import numpy as np

# The custom property that marks the cages this extension made (they are not caged again).
CAGE_TAG = "obbcage_cage"


@contextmanager
def modifiers_off(modifiers: Iterable[bpy.types.Modifier]) -> Iterator[None]:
    """The modifiers hidden from the viewport's evaluation for the block's time (a model read
    without the Mesh Deform that its own cage drives)."""
    states = [(m, m.show_viewport) for m in modifiers]
    for m, _ in states:
        m.show_viewport = False
    try:
        yield
    finally:
        for m, shown in states:
            m.show_viewport = shown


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
    cage[CAGE_TAG] = True
    cage.display_type = "WIRE"
    cage.hide_render = True
    collections = list(source.users_collection) or [bpy.context.scene.collection]
    for collection in collections:
        collection.objects.link(cage)
    return cage


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit vertex normals, the area-weighted mean of the triangles' (zero where they cancel)."""
    n = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]],
                 vertices[faces[:, 2]] - vertices[faces[:, 0]])
    summed = np.stack([sum(np.bincount(faces[:, k], weights=n[:, axis],
                                       minlength=len(vertices)) for k in range(3))
                       for axis in range(3)], axis=1)
    length = np.linalg.norm(summed, axis=1)
    length[length == 0.0] = 1.0
    return summed / length[:, None]


def select_triangles(obj: bpy.types.Object, chosen: np.ndarray) -> bool:
    """Selects, on the object's mesh, the polygons of the chosen triangles (of its loop
    triangles, as world_triangles reads them), with their vertices and edges, so that Edit
    Mode shows them in any select mode. False if the mesh's triangles are not those."""
    mesh = obj.data
    mesh.calc_loop_triangles()
    if len(mesh.loop_triangles) != len(chosen):
        return False
    polygon = np.empty(len(chosen), dtype=np.int64)
    mesh.loop_triangles.foreach_get("polygon_index", polygon)
    faces = np.zeros(len(mesh.polygons), dtype=bool)
    faces[polygon[chosen]] = True
    loop_start = np.empty(len(mesh.polygons), dtype=np.int64)
    mesh.polygons.foreach_get("loop_start", loop_start)
    loop_total = np.empty(len(mesh.polygons), dtype=np.int64)
    mesh.polygons.foreach_get("loop_total", loop_total)
    loop_vertex = np.empty(len(mesh.loops), dtype=np.int64)
    mesh.loops.foreach_get("vertex_index", loop_vertex)
    verts = np.zeros(len(mesh.vertices), dtype=bool)
    for start, total in zip(loop_start[faces], loop_total[faces]):
        verts[loop_vertex[start:start + total]] = True
    edge_verts = np.empty(len(mesh.edges) * 2, dtype=np.int64)
    mesh.edges.foreach_get("vertices", edge_verts)
    edges = verts[edge_verts.reshape(-1, 2)].all(axis=1)
    mesh.polygons.foreach_set("select", faces)
    mesh.vertices.foreach_set("select", verts)
    mesh.edges.foreach_set("select", edges)
    mesh.update()
    return True
