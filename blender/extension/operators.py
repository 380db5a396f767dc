"""The extension's operators: Generate Cage, Generate Cage and Bind, Check Cage, Re-bind.

Invoked from the UI, the first three run obbcage on a worker thread (jobs.Job) and follow it
from a modal timer: progress in the status bar, Esc cancels, and the scene is changed only at
the end, in one go (one undo step; a cancelled or failed run changes nothing). Run from a
script or from the redo panel they run in place (execute). Errors are Blender reports.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Optional

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty

import obbcage

from . import jobs, meshes, precision

# How often the modal timer looks at the worker (seconds): well under the 0.2 s a UI may
# stall, and cheap (it reads two fields).
POLL_SECONDS = 0.1
# How long Esc waits for the worker to stop before giving it up (it stops within one step of
# obbcage's loops; a daemon thread left behind ends with Blender).
CANCEL_WAIT_SECONDS = 1.0


@dataclass
class Task:
    """One run for one object: `label` for the status bar, `function(*args, **kwargs)` run on
    the worker, `finish(context, result)` run on the main thread with its result, returning a
    line for the report."""
    label: str
    function: Callable[..., Any]
    args: tuple[Any, ...]
    kwargs: dict[str, Any]
    finish: Callable[[bpy.types.Context, Any], str]


class Threaded:
    """Runs the operator's tasks one after another, on a worker when invoked from the UI."""

    _tasks: list[Task]
    _done: list[tuple[Task, Any]]
    _job: Optional[jobs.Job]
    _timer: Any

    def tasks(self, context: bpy.types.Context) -> list[Task]:
        raise NotImplementedError

    def _prepare(self, context: bpy.types.Context) -> bool:
        try:
            self._tasks = self.tasks(context)
        except Exception as error:  # a report, never a traceback
            self.report({"ERROR"}, describe(error))
            return False
        self._done = []
        return bool(self._tasks)

    def _finish_all(self, context: bpy.types.Context) -> set[str]:
        lines = []
        failed = False
        for task, result in self._done:
            try:
                lines.append(task.finish(context, result))
            except Exception as error:  # a report, never a traceback
                self.report({"ERROR"}, f"{task.label}: {describe(error)}")
                failed = True
        for line in lines:
            self.report({"INFO"}, line)
        return {"CANCELLED"} if failed and not lines else {"FINISHED"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        if not self._prepare(context):
            return {"CANCELLED"}
        for task in self._tasks:
            try:
                result = task.function(*task.args, **task.kwargs)
            except Exception as error:  # a report, never a traceback
                self.report({"ERROR"}, f"{task.label}: {describe(error)}")
                return {"CANCELLED"}
            self._done.append((task, result))
        return self._finish_all(context)

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        if not self._prepare(context):
            return {"CANCELLED"}
        self._job = None
        self._start_next(context)
        wm = context.window_manager
        self._timer = wm.event_timer_add(POLL_SECONDS, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _start_next(self, context: bpy.types.Context) -> None:
        task = self._tasks[len(self._done)]
        self._job = jobs.Job(task.function, *task.args, **task.kwargs)
        self._status(context)

    def _status(self, context: bpy.types.Context) -> None:
        job = self._job
        assert job is not None
        task = self._tasks[len(self._done)]
        count = f" ({len(self._done) + 1}/{len(self._tasks)})" if len(self._tasks) > 1 else ""
        status_text(context, f"obbcage: {task.label}{count}: {job.stage} {job.fraction:.0%}. "
                             "Esc cancels")

    def _end(self, context: bpy.types.Context) -> None:
        context.window_manager.event_timer_remove(self._timer)
        status_text(context, None)
        self._job = None

    def modal(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        job = self._job
        assert job is not None
        if event.type == "ESC":
            job.cancel()
            job.wait(CANCEL_WAIT_SECONDS)
            self._end(context)
            self.report({"INFO"}, "obbcage: cancelled; nothing was changed")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if not job.done:
            self._status(context)
            return {"PASS_THROUGH"}
        task = self._tasks[len(self._done)]
        if job.error is not None:
            self._end(context)
            self.report({"ERROR"}, f"{task.label}: {describe(job.error)}")
            return {"CANCELLED"}
        self._done.append((task, job.result))
        if len(self._done) < len(self._tasks):
            self._start_next(context)
            return {"PASS_THROUGH"}
        self._end(context)
        return self._finish_all(context)


def describe(error: BaseException) -> str:
    """The line a report gives for an error: obbcage's own messages as they are (they say what
    to do), anything else with its kind, as a bug to report."""
    if isinstance(error, (obbcage.Error, ValueError, RuntimeError)):
        return str(error)
    return f"unexpected {type(error).__name__}: {error} (please report this as a bug)"


def status_text(context: bpy.types.Context, text: Optional[str]) -> None:
    """Shows the text in the status bar (None clears it)."""
    if context.workspace is not None:
        context.workspace.status_text_set(text)


def selected_meshes(context: bpy.types.Context) -> list[bpy.types.Object]:
    """The selected mesh objects, the active one first, cages made by this extension left out."""
    chosen = [o for o in context.selected_objects if o.type == "MESH"]
    active = context.active_object
    if active in chosen:
        chosen.remove(active)
        chosen.insert(0, active)
    return chosen


class CageOptions:
    """The options of a cage, in the redo panel."""

    target_vertices: IntProperty(  # type: ignore[valid-type]
        name="Target Vertices", default=0, min=0, soft_max=1000,
        description="The cage's vertex budget (obbcage's --max-vertices); 0 leaves it to "
                    "obbcage")
    profile: EnumProperty(  # type: ignore[valid-type]
        name="Profile",
        items=[("ours", "Ours", "obbcage's best pipeline (the default)"),
               ("paper", "Paper", "The method of Xian, Lin and Gao (2012) alone")],
        default="ours")
    clearance: FloatProperty(  # type: ignore[valid-type]
        name="Clearance", default=0.0, min=0.0, max=20.0, precision=2, subtype="PERCENTAGE",
        description="How far the cage keeps from the model, in percent of the model's "
                    "bounding-box diagonal; 0 is automatic (obbcage's own, or one Mesh Deform "
                    "cell when binding)")
    resolution: IntProperty(  # type: ignore[valid-type]
        name="Resolution", default=48, min=8, max=512,
        description="Voxels along the model's longest side (obbcage's --resolution)")
    apply_modifiers: BoolProperty(  # type: ignore[valid-type]
        name="Apply Modifiers", default=True,
        description="Cage the mesh as evaluated, with its modifiers applied")


def bounds(vertices: np.ndarray) -> tuple[float, float]:
    """The longest side and the diagonal of the vertices' bounding box."""
    extent = vertices.max(axis=0) - vertices.min(axis=0)
    return float(extent.max()), float(np.linalg.norm(extent))


def volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """The volume the triangles enclose (their signed volume's size)."""
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    return abs(float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum())) / 6.0


def cage_call(vertices: np.ndarray, faces: np.ndarray, options: CageOptions,
              clearance_fraction: Optional[float]) -> dict[str, Any]:
    """obbcage.generate's keywords for the options. A clearance (a fraction of the model's
    diagonal) becomes the improvement's gap, kept by the cage's vertices and, here, by its
    faces too (obbcage's default lets faces come nearer, for a tighter cage)."""
    kwargs: dict[str, Any] = {"profile": options.profile, "resolution": options.resolution}
    if options.target_vertices > 0:
        kwargs["max_vertices"] = options.target_vertices
    if clearance_fraction is not None:
        # The gap is a fraction of obbcage's initial box diagonal, at least the model's: the
        # cage keeps at least the clearance asked for.
        kwargs["params"] = {"improve": {
            "tighten_gap_of_diagonal": clearance_fraction,
            "tightening": {"shrink": {"face_clearance": 1.0}},
        }}
    return kwargs


def cage_summary(name: str, cage: obbcage.Cage) -> str:
    m = cage.report["metrics"]
    return (f"{name}: {len(cage.vertices)} vertices, volume ratio {m['volume_ratio']:.2f}, "
            f"nearest vertex {m['scaled_distance_min']:.2%} of the diagonal")


class Generating(Threaded, CageOptions):
    """Generate Cage, and with `bind` Generate Cage and Bind."""

    bind = False

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return context.mode == "OBJECT" and any(o.type == "MESH" for o in context.selected_objects)

    def clearance_fraction(self, longest: float, diagonal: float) -> Optional[float]:
        return self.clearance / 100.0 if self.clearance > 0 else None

    def choose_precision(self, name: str, vertices: np.ndarray, faces: np.ndarray) -> None:
        pass

    def tasks(self, context: bpy.types.Context) -> list[Task]:
        depsgraph = context.evaluated_depsgraph_get()
        made = []
        for obj in selected_meshes(context):
            vertices, faces = meshes.world_triangles(obj, depsgraph, self.apply_modifiers)
            if len(faces) == 0:
                raise ValueError(f"{obj.name} has no faces to cage")
            self.choose_precision(obj.name, vertices, faces)
            longest, diagonal = bounds(vertices)
            kwargs = cage_call(vertices, faces, self,
                               self.clearance_fraction(longest, diagonal))
            made.append(Task(obj.name, obbcage.generate, (vertices, faces), kwargs,
                             self._finisher(obj.name)))
        return made

    def _finisher(self, name: str) -> Callable[[bpy.types.Context, Any], str]:
        def finish(context: bpy.types.Context, cage: obbcage.Cage) -> str:
            obj = bpy.data.objects[name]
            cage_obj = meshes.new_cage_object(obj, cage.vertices, cage.faces)
            line = cage_summary(cage_obj.name, cage)
            if self.bind:
                line += "; " + self.bind_to(context, obj, cage_obj)
            return line
        return finish

    def bind_to(self, context: bpy.types.Context, obj: bpy.types.Object,
                cage_obj: bpy.types.Object) -> str:
        raise NotImplementedError


class OBJECT_OT_obbcage_generate(Generating, bpy.types.Operator):
    """Make a verified cage of each selected mesh, a wire object NAME_cage beside it"""
    bl_idname = "object.obbcage_generate"
    bl_label = "Generate Cage"
    bl_options = {"REGISTER", "UNDO"}


class OBJECT_OT_obbcage_generate_bind(Generating, bpy.types.Operator):
    """Make a verified cage of each selected mesh and bind a Mesh Deform modifier to it, at a
    precision whose grid cell the cage's clearance covers"""
    bl_idname = "object.obbcage_generate_bind"
    bl_label = "Generate Cage and Bind"
    bl_options = {"REGISTER", "UNDO"}

    bind = True

    precision: IntProperty(  # type: ignore[valid-type]
        name="Precision", default=0, min=0, max=8,
        description="Mesh Deform's precision; 0 chooses 6, or 5 where 6 would bind slowly. "
                    "The cage keeps one of its grid cells from the model (each step up halves "
                    "the cell and multiplies the bind time by ten or more)")

    _chosen: dict[str, int]

    def clearance_fraction(self, longest: float, diagonal: float) -> Optional[float]:
        grid = self._grid
        cell = precision.clearance_for(longest, grid) / diagonal
        return max(cell, self.clearance / 100.0)

    def tasks(self, context: bpy.types.Context) -> list[Task]:
        self._chosen = {}
        return super().tasks(context)

    def choose_precision(self, name: str, vertices: np.ndarray, faces: np.ndarray) -> None:
        if self.precision > 0:
            self._grid = self.precision
        else:
            longest, _ = bounds(vertices)
            self._grid = precision.choose(volume(vertices, faces), longest)
        self._chosen[name] = self._grid

    def bind_to(self, context: bpy.types.Context, obj: bpy.types.Object,
                cage_obj: bpy.types.Object) -> str:
        start = time.perf_counter()
        grid = self._chosen[obj.name]
        modifier = bind_mesh_deform(context, obj, cage_obj, grid)
        return (f"{modifier.name} bound at precision {grid} in "
                f"{time.perf_counter() - start:.1f} s")


def bind_mesh_deform(context: bpy.types.Context, obj: bpy.types.Object,
                     cage_obj: bpy.types.Object, grid: int) -> bpy.types.Modifier:
    """A Mesh Deform modifier on `obj`, last in its stack, bound to `cage_obj`."""
    modifier = obj.modifiers.new(name="Mesh Deform (obbcage)", type="MESH_DEFORM")
    modifier.object = cage_obj
    modifier.precision = grid
    rebind(context, obj, modifier)
    return modifier


def rebind(context: bpy.types.Context, obj: bpy.types.Object,
           modifier: bpy.types.Modifier) -> None:
    """Binds the modifier to its cage as the cage is now (unbinding it first if bound)."""
    with context.temp_override(object=obj, active_object=obj):
        if modifier.is_bound:
            bpy.ops.object.meshdeform_bind(modifier=modifier.name)
        bpy.ops.object.meshdeform_bind(modifier=modifier.name)
    if not modifier.is_bound:
        raise RuntimeError(f"Blender did not bind {modifier.name} of {obj.name}")


def boundary_faces(faces: np.ndarray) -> np.ndarray:
    """Which triangles have an edge not shared by exactly two triangles."""
    edges = np.sort(np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1),
                    axis=2).reshape(-1, 2)
    _, inverse, counts = np.unique(edges, axis=0, return_inverse=True, return_counts=True)
    return (counts[inverse.ravel()] != 2).reshape(-1, 3).any(axis=1)


def verdict(report: dict[str, Any], cage_faces: np.ndarray) -> tuple[str, np.ndarray]:
    """A one-line verdict on obbcage.check's report, naming the faults Blender's bind takes
    silently, and the cage faces to select."""
    v = report["verification"]
    none = np.zeros(len(cage_faces), dtype=bool)
    if report["passed"]:
        return (f"cage passes: closed, manifold, no self-intersection, the model strictly "
                f"inside (volume ratio {report['metrics']['volume_ratio']:.2f})"), none
    if not v["closed"]:
        return (f"open cage ({v['diagnosis']['open_edges']} edges not shared by two faces): "
                "Mesh Deform binds it and mis-deforms the model; close it"), \
            boundary_faces(cage_faces)
    if v["cage_volume"] is not None and v["cage_volume"] < 0:
        return ("faces point inward: Mesh Deform binds this cage and leaves the model "
                "unmoved; use Mesh > Normals > Recalculate Outside"), ~none
    return "cage fails: " + "; ".join(report["failures"]), none


class OBJECT_OT_obbcage_check(Threaded, bpy.types.Operator):
    """Check the selected cage against the active mesh, as obbcage check does: closed,
    outward, no self-intersection, the model strictly inside"""
    bl_idname = "object.obbcage_check"
    bl_label = "Check Cage"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return (context.mode == "OBJECT" and len(selected_meshes(context)) == 2
                and context.active_object is not None and context.active_object.type == "MESH")

    def tasks(self, context: bpy.types.Context) -> list[Task]:
        model, cage = selected_meshes(context)
        depsgraph = context.evaluated_depsgraph_get()
        mv, mf = meshes.world_triangles(model, depsgraph, True)
        cv, cf = meshes.world_triangles(cage, depsgraph, False)
        label = f"{cage.name} around {model.name}"
        cage_name = cage.name

        def finish(context: bpy.types.Context, report: dict[str, Any]) -> str:
            line, select = verdict(report, cf)
            mesh = bpy.data.objects[cage_name].data
            if len(mesh.polygons) == len(cf):  # one triangle a polygon: select the faults
                mesh.polygons.foreach_set("select", select)
                mesh.update()
            if not report["passed"]:
                raise RuntimeError(line)
            return f"{label}: {line}"
        return [Task(label, obbcage.check, (mv, mf, cv, cf), {}, finish)]

    def _finish_all(self, context: bpy.types.Context) -> set[str]:
        status = super()._finish_all(context)
        return {"FINISHED"} if status == {"CANCELLED"} else status


class OBJECT_OT_obbcage_rebind(bpy.types.Operator):
    """Re-bind every Mesh Deform modifier that uses the active cage, after editing it"""
    bl_idname = "object.obbcage_rebind"
    bl_label = "Re-bind"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return context.mode == "OBJECT" and context.active_object is not None

    def execute(self, context: bpy.types.Context) -> set[str]:
        cage = context.active_object
        found = [(o, m) for o in context.scene.objects for m in o.modifiers
                 if m.type == "MESH_DEFORM" and m.object == cage]
        if not found:
            self.report({"ERROR"}, f"no Mesh Deform modifier uses {cage.name}; select the cage")
            return {"CANCELLED"}
        start = time.perf_counter()
        for obj, modifier in found:
            try:
                rebind(context, obj, modifier)
            except RuntimeError as error:
                self.report({"ERROR"}, str(error))
                return {"CANCELLED"}
        self.report({"INFO"}, f"re-bound {len(found)} modifier(s) to {cage.name} in "
                              f"{time.perf_counter() - start:.1f} s")
        return {"FINISHED"}


classes = (OBJECT_OT_obbcage_generate, OBJECT_OT_obbcage_generate_bind,
           OBJECT_OT_obbcage_check, OBJECT_OT_obbcage_rebind)
