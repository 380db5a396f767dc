"""The extension in real Blender (4.2, headless): installed from its built zip, then each
operator as a user runs it. OBBCAGE_BLENDER_ZIP names the zip (`python3 blender/build.py`
prints it; .ci/test builds it and sets this). With OBBCAGE_BLENDER_FIGURES=FOLDER the
similarity test also writes its figures there as JSON (docs/blender.md's table)."""

from __future__ import annotations

import importlib
import json
import math
import os
import time
from pathlib import Path
from typing import Any

import bpy
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "models"
ZIP = os.environ.get("OBBCAGE_BLENDER_ZIP", "")
MODULE = "bl_ext.user_default.obbcage"


@pytest.fixture(scope="session")
def extension() -> Any:
    """The extension, installed from its zip into the session's own user folder and enabled."""
    if not ZIP or not Path(ZIP).is_file():
        pytest.fail("OBBCAGE_BLENDER_ZIP must name the extension's zip (python3 blender/build.py)")
    result = bpy.ops.extensions.package_install_files(
        filepath=ZIP, repo="user_default", enable_on_install=True)
    assert result == {"FINISHED"}
    assert MODULE in bpy.context.preferences.addons
    return importlib.import_module(MODULE)


@pytest.fixture()
def scene(extension: Any) -> bpy.types.Scene:
    """An empty scene, with an undo step to go back to."""
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.ed.undo_push(message="empty scene")
    return bpy.context.scene


def add_model(name: str, path: Path, turned: bool = True) -> bpy.types.Object:
    """A shipped model as a mesh object, selected and active; `turned`: placed away from the
    origin and turned, so that the extension's world-space handling is tested too."""
    import obbcage
    v, f = obbcage.read_mesh(str(path))
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(v.tolist(), [], f.tolist())
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    if turned:
        obj.location = (0.5, -0.25, 0.125)
        obj.rotation_euler = (0.3, 0.0, 0.2)
    bpy.context.view_layer.update()
    select_only(obj)
    return obj


def select_only(*objects: bpy.types.Object) -> None:
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    for o in objects:
        o.select_set(True)
    bpy.context.view_layer.objects.active = objects[0]


def world_rest(obj: bpy.types.Object) -> np.ndarray:
    co = np.array([v.co[:] for v in obj.data.vertices])
    m = np.array(obj.matrix_world)
    return co @ m[:3, :3].T + m[:3, 3]


def world_evaluated(obj: bpy.types.Object, extension: Any) -> np.ndarray:
    co = extension.meshes.evaluated_vertices(obj, bpy.context.evaluated_depsgraph_get())
    m = np.array(obj.matrix_world)
    return co @ m[:3, :3].T + m[:3, 3]


def similarity(points: np.ndarray, centre: np.ndarray, diagonal: float) -> np.ndarray:
    """The test's cage motion: 0.7 rad about z, scale 1.3, and a shift."""
    a = 0.7
    r = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0],
                  [0.0, 0.0, 1.0]])
    shift = np.array([0.3, -0.2, 0.1]) * diagonal
    return (points - centre) @ r.T * 1.3 + centre + shift


def move_cage_by_similarity(obj: bpy.types.Object, cage: bpy.types.Object,
                            extension: Any) -> tuple[np.ndarray, np.ndarray]:
    """Moves the cage by the similarity about the model's box centre and returns the model as
    Mesh Deform then gives it (world space) and each vertex's distance from the similarity's
    image of it, over the model's diagonal."""
    rest = world_rest(obj)
    lo, hi = rest.min(axis=0), rest.max(axis=0)
    diagonal = float(np.linalg.norm(hi - lo))
    centre = (lo + hi) / 2
    cage_rest = np.array([v.co[:] for v in cage.data.vertices])
    for v, p in zip(cage.data.vertices, similarity(cage_rest, centre, diagonal)):
        v.co = p
    cage.data.update()
    posed = world_evaluated(obj, extension)
    error = np.linalg.norm(posed - similarity(rest, centre, diagonal), axis=1) / diagonal
    return posed, error


def test_installs_from_its_zip_with_its_menu_and_panel(extension: Any) -> None:
    for op in ("obbcage_generate", "obbcage_generate_bind", "obbcage_check", "obbcage_rebind"):
        assert hasattr(bpy.types, f"OBJECT_OT_{op}"), op
    assert hasattr(bpy.types, "VIEW3D_MT_obbcage")
    assert bpy.types.VIEW3D_PT_obbcage.bl_region_type == "UI"
    import obbcage
    # The module comes from the wheel in the zip, not from anywhere else on the machine.
    assert "extensions" in obbcage.__file__, obbcage.__file__


@pytest.mark.parametrize("model,turned", [("homer.off", False), ("horse.off", True)])
def test_generate_and_bind_follows_a_similarity_of_the_cage(scene: Any, extension: Any,
                                                            model: str, turned: bool) -> None:
    obj = add_model(model.split(".")[0], MODELS / model, turned)
    rest = world_rest(obj)
    start = time.perf_counter()
    assert bpy.ops.object.obbcage_generate_bind() == {"FINISHED"}
    seconds = time.perf_counter() - start
    cage = bpy.data.objects[f"{obj.name}_cage"]
    assert cage.display_type == "WIRE"
    assert list(cage.users_collection) == list(obj.users_collection)
    modifier = obj.modifiers[-1]
    assert modifier.type == "MESH_DEFORM" and modifier.is_bound and modifier.object == cage
    longest = float((rest.max(axis=0) - rest.min(axis=0)).max())
    faces = np.array([p.vertices[:] for p in obj.data.polygons])
    assert modifier.precision == extension.precision.choose(
        extension.operators.volume(rest, faces), longest)

    # At rest the modifier gives the model back.
    lo, hi = rest.min(axis=0), rest.max(axis=0)
    diagonal = float(np.linalg.norm(hi - lo))
    assert np.abs(world_evaluated(obj, extension) - rest).max() < 1e-4 * diagonal

    posed, error = move_cage_by_similarity(obj, cage, extension)
    within = float(np.mean(error < 1e-3))
    unmoved = int(np.sum(np.linalg.norm(posed - rest, axis=1) < 1e-6 * diagonal))
    figures = {"model": model, "vertices": len(rest), "cage_vertices": len(cage.data.vertices),
               "precision": modifier.precision, "generate_and_bind_seconds": round(seconds, 2),
               "within_1e-3": round(within, 4), "max_error": float(error.max())}
    print(json.dumps(figures))
    if os.environ.get("OBBCAGE_BLENDER_FIGURES"):
        out = Path(os.environ["OBBCAGE_BLENDER_FIGURES"])
        out.mkdir(parents=True, exist_ok=True)
        (out / f"{model}.json").write_text(json.dumps(figures, indent=1) + "\n")
    assert unmoved == 0
    assert within >= 0.99, figures


def test_check_cage_passes_a_good_cage_and_names_a_flipped_or_open_one(
        scene: Any, extension: Any) -> None:
    obj = add_model("spot", MODELS / "spot.obj")
    assert bpy.ops.object.obbcage_generate() == {"FINISHED"}
    cage = bpy.data.objects["spot_cage"]
    select_only(obj, cage)
    assert bpy.ops.object.obbcage_check() == {"FINISHED"}

    vertices = np.array([v.co[:] for v in cage.data.vertices])
    faces = np.array([p.vertices[:] for p in cage.data.polygons])
    flipped = extension.meshes.new_cage_object(obj, vertices, faces[:, ::-1])
    select_only(obj, flipped)
    with pytest.raises(RuntimeError, match="faces point inward"):
        bpy.ops.object.obbcage_check()
    assert all(p.select for p in flipped.data.polygons)

    opened = extension.meshes.new_cage_object(obj, vertices, faces[1:])
    select_only(obj, opened)
    with pytest.raises(RuntimeError, match="open cage"):
        bpy.ops.object.obbcage_check()
    selected = [p.index for p in opened.data.polygons if p.select]
    assert 0 < len(selected) <= 3  # the faces around the hole
    # Edit Mode shows those faces, no more (its selection comes from the vertices).
    select_only(opened)
    bpy.ops.object.mode_set(mode="EDIT")
    shown = opened.data.total_face_sel
    bpy.ops.object.mode_set(mode="OBJECT")
    assert 0 < shown <= len(selected) + 3, shown


def test_check_judges_the_model_at_rest_not_as_its_own_cage_deforms_it(
        scene: Any, extension: Any) -> None:
    obj = add_model("homer", MODELS / "homer.off")
    assert bpy.ops.object.obbcage_generate_bind(precision=4) == {"FINISHED"}
    cage = bpy.data.objects["homer_cage"]
    centre = np.array([v.co[:] for v in cage.data.vertices]).mean(axis=0)
    for v in cage.data.vertices:  # shrunk into the model, which the modifier shrinks along
        v.co = centre + 0.8 * (np.array(v.co[:]) - centre)
    cage.data.update()
    select_only(obj, cage)
    with pytest.raises(RuntimeError, match="inside"):
        bpy.ops.object.obbcage_check()


def test_a_second_run_replaces_the_modifier_and_never_cages_a_cage(scene: Any,
                                                                    extension: Any) -> None:
    obj = add_model("homer", MODELS / "homer.off")
    assert bpy.ops.object.obbcage_generate_bind(precision=4) == {"FINISHED"}
    first = bpy.data.objects["homer_cage"]
    select_only(obj, first)  # the cage selected too: it is left out
    assert bpy.ops.object.obbcage_generate_bind(precision=4) == {"FINISHED"}
    assert "homer_cage_cage" not in bpy.data.objects
    deforms = [m for m in obj.modifiers if m.type == "MESH_DEFORM"]
    assert len(deforms) == 1 and deforms[0].object.name == "homer_cage.001"
    # The second cage was made of the model at rest, not as the first cage deformed it.
    rest = world_rest(obj)
    assert np.abs(world_evaluated(obj, extension) - rest).max() < 1e-4


def test_without_applied_modifiers_the_mesh_deform_comes_first(scene: Any,
                                                               extension: Any) -> None:
    obj = add_model("homer", MODELS / "homer.off")
    array = obj.modifiers.new("array", "ARRAY")
    array.count = 2
    assert bpy.ops.object.obbcage_generate_bind(precision=4, apply_modifiers=False) == \
        {"FINISHED"}
    assert [m.type for m in obj.modifiers] == ["MESH_DEFORM", "ARRAY"]
    assert len(bpy.data.objects["homer_cage"].data.vertices) < 200


def test_rebind_binds_again_after_the_cage_is_edited(scene: Any, extension: Any) -> None:
    obj = add_model("homer", MODELS / "homer.off")
    assert bpy.ops.object.obbcage_generate_bind(precision=4) == {"FINISHED"}
    cage = bpy.data.objects["homer_cage"]
    rest = world_rest(obj)
    for v in cage.data.vertices:  # an edit: the cage grown by 10% about its centre
        v.co = v.co * 1.1
    cage.data.update()
    moved = world_evaluated(obj, extension)
    assert np.abs(moved - rest).max() > 1e-3
    select_only(cage)
    assert bpy.ops.object.obbcage_rebind() == {"FINISHED"}
    assert np.abs(world_evaluated(obj, extension) - rest).max() < 1e-4


def test_bad_input_is_a_report_and_changes_nothing(scene: Any, extension: Any) -> None:
    mesh = bpy.data.meshes.new("points")
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [])
    obj = bpy.data.objects.new("points", mesh)
    bpy.context.scene.collection.objects.link(obj)
    select_only(obj)
    before = sorted(o.name for o in bpy.data.objects)
    with pytest.raises(RuntimeError, match="no selected mesh has faces to cage"):
        bpy.ops.object.obbcage_generate()
    assert sorted(o.name for o in bpy.data.objects) == before


def test_undo_removes_the_cage_and_the_modifier_in_one_step(scene: Any,
                                                            extension: Any) -> None:
    obj = add_model("homer", MODELS / "homer.off")
    bpy.ops.ed.undo_push(message="homer added")
    # As the UI calls it: EXEC_DEFAULT with undo (a call from Python pushes no undo step
    # unless asked), so that the operator's own undo step is the one taken back.
    assert bpy.ops.object.obbcage_generate_bind("EXEC_DEFAULT", True, precision=4) == {"FINISHED"}
    assert "homer_cage" in bpy.data.objects and len(bpy.data.objects["homer"].modifiers) == 1
    bpy.ops.ed.undo()
    assert "homer_cage" not in bpy.data.objects
    assert len(bpy.data.objects["homer"].modifiers) == 0
    assert sorted(o.name for o in bpy.data.objects) == ["homer"]


def test_a_run_on_its_worker_thread_cancels_within_a_second(extension: Any) -> None:
    import obbcage
    v, f = obbcage.read_mesh(str(MODELS / "armadillo.obj"))
    job = extension.jobs.Job(obbcage.generate, v, f, resolution=160)
    deadline = time.monotonic() + 60
    while job.stage == "starting" and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not job.done, "the run ended before it could be cancelled"
    asked = time.monotonic()
    job.cancel()
    assert job.wait(5.0)
    assert time.monotonic() - asked < 1.0
    assert isinstance(job.error, obbcage.Cancelled), job.error


def test_precision_rule_keeps_one_grid_cell_between_cage_and_model(extension: Any) -> None:
    p = extension.precision
    # Blender's grid at precision 5 has 34 cells over the padded box: about 1/30 of the side.
    assert p.cell_size(1.0, 5) == pytest.approx(34.2 / (30 * 34))
    for grid in (4, 5, 6, 7):
        c = p.clearance_for(1.0, grid)
        assert c == pytest.approx(p.cell_size(1.0 + 2 * c, grid))
        assert p.cell_size(1.0, grid + 1) < p.cell_size(1.0, grid) / 1.9


def render(path: Path, objects: list[bpy.types.Object], size: tuple[int, int]) -> None:
    """A Workbench picture (it renders headless) of the objects, from the front and a little
    above, each in its object colour."""
    scene = bpy.context.scene
    for o in scene.objects:
        o.hide_render = o not in objects
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.color_type = "OBJECT"
    scene.display.shading.light = "STUDIO"
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.film_transparent = False
    points = np.concatenate([world_rest(o) for o in objects])
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, radius = (lo + hi) / 2, float(np.linalg.norm(hi - lo)) / 2
    camera = bpy.data.objects.get("picture camera")
    if camera is None:
        camera = bpy.data.objects.new("picture camera", bpy.data.cameras.new("picture camera"))
        scene.collection.objects.link(camera)
    camera.data.type = "ORTHO"
    camera.data.ortho_scale = 2.2 * radius
    # From the side: along the horizontal axis on which the objects are thinnest, a little
    # from the front and above.
    extent = hi - lo
    side = np.zeros(3)
    thin = 0 if extent[0] < extent[1] else 1
    side[thin], side[1 - thin], side[2] = -4.0, -1.2, 1.0
    camera.location = (centre + radius * side).tolist()
    direction = centre - np.array(camera.location)
    camera.rotation_euler = mathutils_track(direction)
    scene.camera = camera
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)


def mathutils_track(direction: np.ndarray) -> Any:
    import mathutils
    return mathutils.Vector(direction.tolist()).to_track_quat("-Z", "Y").to_euler()


def wire_copy(cage: bpy.types.Object, diagonal: float) -> bpy.types.Object:
    """The cage as a renderable wireframe (Workbench draws no wire display)."""
    copy = bpy.data.objects.new(f"{cage.name} wire", cage.data)
    bpy.context.scene.collection.objects.link(copy)
    wire = copy.modifiers.new("wire", "WIREFRAME")
    wire.thickness = 0.004 * diagonal
    copy.color = (0.85, 0.25, 0.1, 1.0)
    return copy


def install_diagram(path: Path, zip_name: str, scale: float) -> None:
    """The README's picture of the install: the menu path as steps, rendered like the others
    (Blender's own preferences window cannot be drawn headless)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    steps = ["Edit > Preferences", "Get Extensions", "v  (the menu, top right)",
             "Install from Disk...", zip_name]
    for i, text in enumerate(steps):
        y = -1.3 * i
        curve = bpy.data.curves.new(f"step {i}", "FONT")
        curve.body, curve.size, curve.align_x, curve.align_y = text, 0.45, "CENTER", "CENTER"
        label = bpy.data.objects.new(f"step {i}", curve)
        scene.collection.objects.link(label)
        label.location, label.color = (0.0, y, 0.01), (0.05, 0.05, 0.05, 1.0)
        bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.0, y, 0.0))
        box = bpy.context.active_object
        box.scale = (6.6, 1.0, 1.0)
        box.color = (0.95, 0.62, 0.35, 1.0) if i == 3 else (0.86, 0.88, 0.91, 1.0)
    camera = bpy.data.objects.new("picture camera", bpy.data.cameras.new("picture camera"))
    scene.collection.objects.link(camera)
    camera.data.type, camera.data.ortho_scale = "ORTHO", 7.4
    camera.location = (0.0, -2.6, 10.0)
    scene.camera = camera
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.color_type = "OBJECT"
    scene.display.shading.light = "FLAT"
    scene.view_settings.view_transform = "Standard"
    scene.render.resolution_x, scene.render.resolution_y = int(480 * scale), int(520 * scale)
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)


def test_pictures_of_the_workflow(scene: Any, extension: Any, tmp_path: Path) -> None:
    """The docs' pictures (docs/blender.md), rendered headless: the model, the cage over it,
    and the model posed by its cage (the cage's front half turned). With
    OBBCAGE_BLENDER_FIGURES=FOLDER they go there at the docs' size."""
    out = Path(os.environ.get("OBBCAGE_BLENDER_FIGURES") or tmp_path)
    size = (560, 420) if os.environ.get("OBBCAGE_BLENDER_FIGURES") else (240, 180)
    obj = add_model("horse", MODELS / "horse.off")
    obj.rotation_euler = (math.pi / 2, 0.0, 0.0)  # the file's y up is Blender's z up
    obj.location = (0.0, 0.0, 0.0)
    obj.color = (0.75, 0.75, 0.72, 1.0)
    assert bpy.ops.object.obbcage_generate_bind() == {"FINISHED"}
    cage = bpy.data.objects["horse_cage"]
    rest = world_rest(obj)
    diagonal = float(np.linalg.norm(rest.max(axis=0) - rest.min(axis=0)))
    wire = wire_copy(cage, diagonal)
    render(out / "blender.model.png", [obj], size)
    render(out / "blender.cage.png", [obj, wire], size)
    # A pose: the head raised. The cage's vertices above mid-height and in the third of its
    # length nearest its highest point are turned up by 0.6 rad about that third's start.
    co = np.array([v.co[:] for v in cage.data.vertices])
    axis = int(np.argmax((co.max(axis=0) - co.min(axis=0))[:2]))
    top = co[np.argmax(co[:, 2])]
    sign = 1.0 if top[axis] > co[:, axis].mean() else -1.0
    along = sign * co[:, axis]
    start = float(np.percentile(along, 67))
    height = float(np.median(co[:, 2]))
    for v, p, x in zip(cage.data.vertices, co, along):
        if x > start and p[2] > height:
            a, b = x - start, p[2] - height
            turn = 0.6
            q = p.copy()
            q[axis] = sign * (start + math.cos(turn) * a - math.sin(turn) * b)
            q[2] = height + math.sin(turn) * a + math.cos(turn) * b
            v.co = q
    cage.data.update()
    render(out / "blender.posed.png", [obj, wire], size)
    posed = world_evaluated(obj, extension)
    assert np.abs(posed - rest).max() > 0.01 * diagonal  # the pose moved the model
    install_diagram(out / "blender.install.png", Path(ZIP).name, size[0] / 560)
    for name in ("blender.model.png", "blender.cage.png", "blender.posed.png",
                 "blender.install.png"):
        image = bpy.data.images.load(str(out / name))
        pixels = np.array(image.pixels[:]).reshape(-1, 4)
        assert pixels[:, :3].std() > 0.05, f"{name} is blank"


def test_auto_precision_drops_one_step_where_the_bind_would_be_slow(extension: Any) -> None:
    p = extension.precision
    # A thin rod, 1 x 0.1 x 0.1: few cells inside; a unit cube: about 2 x 62^3 at 6.
    assert p.choose(0.01, 1.0) == p.PREFERRED_PRECISION
    assert p.choose(1.0, 1.0) == p.PREFERRED_PRECISION - 1
    assert p.estimated_cells(1.0, 1.0, 6) > p.MAX_BIND_CELLS


class Event:
    """What the modal handler reads of a Blender event."""

    def __init__(self, kind: str) -> None:
        self.type = kind


def modal_run(extension: Any, escape_after_progress: bool = False) -> tuple[set[str], Any, Any]:
    """Drives Generate Cage's modal path as Blender's event loop would (a headless session has
    none): invoke's set-up, then timer events every 0.05 s, or Esc once the run has begun."""
    class Modal(extension.operators.Generating):
        target_vertices, profile, clearance, resolution, apply_modifiers = 0, "ours", 0.0, 48, True
        reports: list[tuple[set[str], str]] = []

        def report(self, kinds: set[str], message: str) -> None:
            self.reports.append((kinds, message))

    op = Modal()
    context = bpy.context
    assert op._begin(context)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        time.sleep(0.05)
        job = op._job
        if escape_after_progress and job.stage not in ("starting", "load"):
            asked = time.monotonic()
            assert op.modal(context, Event("ESC")) == {"RUNNING_MODAL"}
            assert time.monotonic() - asked < 0.2  # Esc never holds the UI
            while True:
                time.sleep(0.05)
                status = op.modal(context, Event("TIMER"))
                if status != {"PASS_THROUGH"}:
                    assert time.monotonic() - asked < 1.0  # stopped within a second
                    return status, op, job
        status = op.modal(context, Event("TIMER"))
        if status != {"PASS_THROUGH"}:
            return status, op, job
    pytest.fail("the modal run did not end within 120 s")


def test_modal_run_cages_each_selected_mesh_one_by_one(scene: Any, extension: Any) -> None:
    homer = add_model("homer", MODELS / "homer.off")
    spot = add_model("spot", MODELS / "spot.obj")
    select_only(spot, homer)
    status, op, _ = modal_run(extension)
    assert status == {"FINISHED"}
    assert {"homer_cage", "spot_cage"} <= set(bpy.data.objects.keys())
    assert [m for k, m in op.reports if k == {"INFO"}][0].startswith("spot_cage:")


def test_esc_cancels_a_modal_run_within_a_second_and_changes_nothing(scene: Any,
                                                                    extension: Any) -> None:
    add_model("armadillo", MODELS / "armadillo.obj")
    before = sorted(bpy.data.objects.keys())
    status, op, job = modal_run(extension, escape_after_progress=True)
    assert status == {"CANCELLED"}
    import obbcage
    assert job.done and isinstance(job.error, obbcage.Cancelled), job.error
    assert sorted(bpy.data.objects.keys()) == before
    assert op.reports[-1][1] == "obbcage: cancelled; nothing was changed"
