"""The extension's operators: Generate Cage, Generate Cage and Bind, Check Cage, Re-bind.

Invoked from the UI, the first three run obbcage on a worker thread (jobs.Job) and follow it
from a modal timer: progress in the status bar, Esc cancels, and the scene is changed only at
the end, in one go (one undo step; a cancelled run changes nothing, and an object whose run
failed is left as it was). Run from a script or from the redo panel they run in place
(execute). Errors are Blender reports, never tracebacks.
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
# The name of the Mesh Deform modifiers this extension adds (Blender numbers clashes).
MODIFIER_NAME = "Mesh Deform (obbcage)"


@dataclass
class Task:
    """One run for one object: `label` for the status bar, `function(*args, **kwargs)` run on
    the worker, `finish(context, result)` run on the main thread with its result, returning a
    line for the report. A `finish` that raises has undone what it did."""
    label: str
    function: Callable[..., Any]
    args: tuple[Any, ...]
    kwargs: dict[str, Any]
    finish: Callable[[bpy.types.Context, Any], str]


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


class Threaded:
    """Runs the operator's tasks one after another, on a worker when invoked from the UI."""

    _tasks: list[Task]
    _done: list[tuple[Task, Any]]
    _failed: list[str]
    _job: Optional[jobs.Job]
    _cancelling: bool
    _timer: Any

    def tasks(self, context: bpy.types.Context) -> list[Task]:
        raise NotImplementedError

    def _prepare(self, context: bpy.types.Context) -> bool:
        self._done, self._failed = [], []
        try:
            self._tasks = self.tasks(context)
        except Exception as error:  # a report, never a traceback
            self.report({"ERROR"}, describe(error))
            return False
        return bool(self._tasks)

    def _failure(self, task: Task, error: BaseException) -> None:
        self.report({"ERROR"}, f"{task.label}: {describe(error)}")
        self._failed.append(task.label)

    def _finish_all(self, context: bpy.types.Context) -> set[str]:
        lines = []
        for task, result in self._done:
            try:
                lines.append(task.finish(context, result))
            except Exception as error:  # a report, never a traceback
                self._failure(task, error)
        for line in lines:
            if line:
                self.report({"INFO"}, line)
        # FINISHED whenever the scene changed, so that the change is one undo step.
        return {"FINISHED"} if lines else {"CANCELLED"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        if not self._prepare(context):
            return {"CANCELLED"}
        for task in self._tasks:
            try:
                self._done.append((task, task.function(*task.args, **task.kwargs)))
            except Exception as error:  # a report, never a traceback
                self._failure(task, error)
        return self._finish_all(context)

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        if not self._begin(context):
            return {"CANCELLED"}
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _begin(self, context: bpy.types.Context) -> bool:
        """The modal run's start: the tasks made, the first one's worker started, the timer."""
        if not self._prepare(context):
            return False
        self._job, self._cancelling = None, False
        self._start_next(context)
        self._timer = context.window_manager.event_timer_add(POLL_SECONDS,
                                                              window=context.window)
        return True

    def _started(self) -> int:
        return len(self._done) + len(self._failed)

    def _start_next(self, context: bpy.types.Context) -> None:
        task = self._tasks[self._started()]
        self._job = jobs.Job(task.function, *task.args, **task.kwargs)
        self._status(context)

    def _status(self, context: bpy.types.Context) -> None:
        job = self._job
        assert job is not None
        task = self._tasks[self._started()]
        count = f" ({self._started() + 1}/{len(self._tasks)})" if len(self._tasks) > 1 else ""
        what = "cancelling" if self._cancelling else f"{job.stage} {job.fraction:.0%}. Esc cancels"
        status_text(context, f"obbcage: {task.label}{count}: {what}")

    def _end(self, context: bpy.types.Context) -> None:
        context.window_manager.event_timer_remove(self._timer)
        status_text(context, None)
        self._job = None

    def cancel(self, context: bpy.types.Context) -> None:
        """Blender ends the modal run (a file loaded, the window closed): the worker is told
        to stop and the status bar is cleared."""
        if self._job is not None:
            self._job.cancel()
            self._end(context)

    def modal(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        job = self._job
        assert job is not None
        if event.type == "ESC" and not self._cancelling:
            # The worker stops within one step of obbcage's loops; the timer sees it end, so
            # the UI never waits here.
            job.cancel()
            self._cancelling = True
            self._status(context)
            return {"RUNNING_MODAL"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if not job.done:
            self._status(context)
            return {"PASS_THROUGH"}
        if self._cancelling:
            self._end(context)
            self.report({"INFO"}, "obbcage: cancelled; nothing was changed")
            return {"CANCELLED"}
        task = self._tasks[self._started()]
        if job.error is not None:
            self._failure(task, job.error)
        else:
            self._done.append((task, job.result))
        if self._started() < len(self._tasks):
            self._start_next(context)
            return {"PASS_THROUGH"}
        self._end(context)
        return self._finish_all(context)


def selected_meshes(context: bpy.types.Context, cages: bool = False) -> list[bpy.types.Object]:
    """The selected mesh objects, the active one first; the cages this extension made are left
    out unless `cages`."""
    chosen = [o for o in context.selected_objects
              if o.type == "MESH" and (cages or not o.get(meshes.CAGE_TAG))]
    active = context.active_object
    if active in chosen:
        chosen.remove(active)
        chosen.insert(0, active)
    return chosen


def live_object(name: str) -> bpy.types.Object:
    """The object of that name, still a mesh at the end of its run."""
    obj = bpy.data.objects.get(name)
    if obj is None or obj.type != "MESH":
        raise RuntimeError(f"{name} was renamed or deleted during the run; run it again")
    return obj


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
                    "bounding-box diagonal; 0 is automatic (obbcage's tightest cage, or one "
                    "Mesh Deform cell when binding)")
    resolution: IntProperty(  # type: ignore[valid-type]
        name="Resolution", default=48, min=8, max=512,
        description="Voxels along the model's longest side (obbcage's --resolution)")
    apply_modifiers: BoolProperty(  # type: ignore[valid-type]
        name="Apply Modifiers", default=True,
        description="Cage the mesh as evaluated, with its modifiers applied (its own obbcage "
                    "Mesh Deform left out)")


def bounds(vertices: np.ndarray) -> tuple[float, float]:
    """The longest side and the diagonal of the vertices' bounding box."""
    extent = vertices.max(axis=0) - vertices.min(axis=0)
    return float(extent.max()), float(np.linalg.norm(extent))


def volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """The volume the triangles enclose (their signed volume's size)."""
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    return abs(float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum())) / 6.0


def cage_with_clearance(vertices: np.ndarray, faces: np.ndarray, clearance: float, *,
                        progress: Any = None, cancel: Any = None,
                        **options: Any) -> tuple[obbcage.Cage, dict[str, Any]]:
    """Runs on the worker (numpy and obbcage only). A cage about `clearance` (model units) or
    more from the model: obbcage's cage of the model with each vertex pushed out along its
    normal by the clearance, then checked against the model itself by obbcage.check (the
    figures reported are that check's). With no clearance, obbcage's own cage."""
    if clearance <= 0.0:
        cage = obbcage.generate(vertices, faces, progress=progress, cancel=cancel, **options)
        return cage, cage.report
    grown = vertices + clearance * meshes.vertex_normals(vertices, faces)
    cage = obbcage.generate(grown, faces, progress=progress, cancel=cancel, **options)
    report = obbcage.check(vertices, faces, cage.vertices, cage.faces, progress=progress,
                           cancel=cancel)
    if not report["passed"]:
        raise obbcage.Error("the cage of the model grown by the clearance fails its check "
                            "against the model (" + "; ".join(report["failures"]) + "); try a "
                            "smaller clearance or a higher resolution")
    return cage, report


def obbcage_modifiers(obj: bpy.types.Object) -> list[bpy.types.Modifier]:
    """The Mesh Deform modifiers on the object that drive it by a cage of this extension."""
    return [m for m in obj.modifiers if m.type == "MESH_DEFORM" and m.object is not None
            and m.object.get(meshes.CAGE_TAG)]


class Generating(Threaded, CageOptions):
    """Generate Cage, and with `bind` Generate Cage and Bind."""

    bind = False

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return context.mode == "OBJECT" and bool(selected_meshes(context))

    def clearance_and_precision(self, vertices: np.ndarray,
                                faces: np.ndarray) -> tuple[float, int]:
        """The clearance in model units and the precision to bind at (0: no bind)."""
        _, diagonal = bounds(vertices)
        return self.clearance / 100.0 * diagonal, 0

    def tasks(self, context: bpy.types.Context) -> list[Task]:
        made = []
        for obj in selected_meshes(context):
            with meshes.modifiers_off(obbcage_modifiers(obj)):
                depsgraph = context.evaluated_depsgraph_get()
                vertices, faces = meshes.world_triangles(obj, depsgraph, self.apply_modifiers)
            if len(faces) == 0:
                self.report({"WARNING"}, f"{obj.name} has no faces to cage; left out")
                continue
            clearance, grid = self.clearance_and_precision(vertices, faces)
            options: dict[str, Any] = {"profile": self.profile, "resolution": self.resolution}
            if self.target_vertices > 0:
                options["max_vertices"] = self.target_vertices
            made.append(Task(obj.name, cage_with_clearance, (vertices, faces, clearance),
                             options, self._finisher(obj.name, grid)))
        if not made:
            raise ValueError("no selected mesh has faces to cage")
        return made

    def _finisher(self, name: str, grid: int) -> Callable[[bpy.types.Context, Any], str]:
        def finish(context: bpy.types.Context, made: tuple[obbcage.Cage, dict[str, Any]]) -> str:
            cage, report = made
            obj = live_object(name)
            cage_obj = meshes.new_cage_object(obj, cage.vertices, cage.faces)
            m = report["metrics"]
            line = (f"{cage_obj.name}: {len(cage.vertices)} vertices, volume ratio "
                    f"{m['volume_ratio']:.2f}")
            if grid:
                try:
                    line += "; " + bind_new(context, obj, cage_obj, grid, self.apply_modifiers)
                except Exception:
                    bpy.data.objects.remove(cage_obj)
                    raise
            return line
        return finish


class OBJECT_OT_obbcage_generate(Generating, bpy.types.Operator):
    """Make a verified cage of each selected mesh, a wire object NAME_cage beside it"""
    bl_idname = "object.obbcage_generate"
    bl_label = "Generate Cage"
    bl_options = {"REGISTER", "UNDO"}


class OBJECT_OT_obbcage_generate_bind(Generating, bpy.types.Operator):
    """Make a verified cage of each selected mesh and bind a Mesh Deform modifier to it, the
    cage one of its grid cells from the model"""
    bl_idname = "object.obbcage_generate_bind"
    bl_label = "Generate Cage and Bind"
    bl_options = {"REGISTER", "UNDO"}

    precision: IntProperty(  # type: ignore[valid-type]
        name="Precision", default=0, min=0, max=8,
        description="Mesh Deform's precision; 0 chooses 6, or 5 where 6 would bind slowly. "
                    "The cage keeps one of its grid cells from the model (each step up halves "
                    "the cell and multiplies the bind time by ten or more)")

    def clearance_and_precision(self, vertices: np.ndarray,
                                faces: np.ndarray) -> tuple[float, int]:
        longest, diagonal = bounds(vertices)
        grid = self.precision or precision.choose(volume(vertices, faces), longest)
        cell = precision.clearance_for(longest, grid)
        return max(cell, self.clearance / 100.0 * diagonal), grid


def bind_new(context: bpy.types.Context, obj: bpy.types.Object, cage_obj: bpy.types.Object,
             grid: int, last: bool) -> str:
    """Replaces the object's obbcage Mesh Deform by one bound to `cage_obj`: last in the stack
    when the cage was made of the evaluated mesh, first when of the mesh itself. On failure
    the object is left as it was."""
    old = obbcage_modifiers(obj)
    modifier = obj.modifiers.new(name=MODIFIER_NAME, type="MESH_DEFORM")
    modifier.object = cage_obj
    modifier.precision = grid
    with meshes.modifiers_off(old):
        if not last:
            with context.temp_override(object=obj, active_object=obj):
                bpy.ops.object.modifier_move_to_index(modifier=modifier.name, index=0)
        start = time.perf_counter()
        try:
            rebind(context, obj, modifier)
        except Exception:
            obj.modifiers.remove(modifier)
            raise
        seconds = time.perf_counter() - start
    for m in old:
        obj.modifiers.remove(m)
    replaced = f", replacing {len(old)}" if old else ""
    return f"{modifier.name} bound at precision {grid} in {seconds:.1f} s{replaced}"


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
    silently, and the cage triangles to select."""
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
        return (context.mode == "OBJECT" and len(selected_meshes(context, cages=True)) == 2
                and context.active_object is not None and context.active_object.type == "MESH")

    def tasks(self, context: bpy.types.Context) -> list[Task]:
        model, cage = selected_meshes(context, cages=True)
        # The model at rest: without the Mesh Deform modifiers this cage drives.
        driven = [m for m in model.modifiers if m.type == "MESH_DEFORM" and m.object == cage]
        with meshes.modifiers_off(driven):
            depsgraph = context.evaluated_depsgraph_get()
            mv, mf = meshes.world_triangles(model, depsgraph, True)
            cv, cf = meshes.world_triangles(cage, depsgraph, True)
        label = f"{cage.name} around {model.name}"
        cage_name = cage.name

        def finish(context: bpy.types.Context, report: dict[str, Any]) -> str:
            line, select = verdict(report, cf)
            cage_obj = live_object(cage_name)
            shown = meshes.select_triangles(cage_obj, select)
            if not report["passed"]:
                where = "" if shown or not select.any() else \
                    " (the cage has modifiers: the faults are not selected)"
                self.report({"ERROR"}, f"{label}: {line}{where}")
                return ""  # the selection changed: an undo step, with the error reported
            return f"{label}: {line}"
        return [Task(label, obbcage.check, (mv, mf, cv, cf), {}, finish)]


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
        bound = 0
        for obj, modifier in found:
            try:
                rebind(context, obj, modifier)
                bound += 1
            except RuntimeError as error:
                self.report({"ERROR"}, str(error))
        if bound:
            self.report({"INFO"}, f"re-bound {bound} modifier(s) to {cage.name} in "
                                  f"{time.perf_counter() - start:.1f} s")
        return {"FINISHED"} if bound else {"CANCELLED"}


classes = (OBJECT_OT_obbcage_generate, OBJECT_OT_obbcage_generate_bind,
           OBJECT_OT_obbcage_check, OBJECT_OT_obbcage_rebind)
