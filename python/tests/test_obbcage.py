"""Tests of the Python module against the command line it mirrors.

The command line is the release binary of this checkout (OBBCAGE_BIN, by default
target/release/obbcage, which `cargo test --release` builds first in .ci/test). Every model is
one of models/.
"""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import obbcage

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "models"
BIN = Path(os.environ.get("OBBCAGE_BIN", ROOT / "target" / "release" / "obbcage"))

# Keys of a report that name files or clocks: the rest must be the same bytes.
RUN_KEYS = ("input", "output", "timings")


def cli(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    assert BIN.exists(), f"{BIN} is missing: build it with cargo build --release"
    return subprocess.run([str(BIN), *args], capture_output=True, text=True, check=check)


def without_run_keys(report: dict) -> dict:
    return {k: v for k, v in report.items() if k not in RUN_KEYS}


FLAG_SETS = {
    "defaults": ({}, []),
    "budget": (
        {"max_vertices": 40, "min_vertices": 40, "resolution": 40, "threads": 1},
        ["--max-vertices", "40", "--min-vertices", "40", "--resolution", "40", "--threads", "1"],
    ),
}


@pytest.mark.parametrize("model", ["homer.off", "bunny.off", "torus.stl"])
@pytest.mark.parametrize("flags", list(FLAG_SETS))
def test_the_same_cage_byte_for_byte_as_the_command_line(tmp_path: Path, model: str,
                                                         flags: str) -> None:
    keywords, cli_flags = FLAG_SETS[flags]
    V, F = obbcage.read_mesh(MODELS / model)
    cage = obbcage.generate(V, F, **keywords)
    mine, report = tmp_path / "py.obj", tmp_path / "py.json"
    cage.write(mine, report=report)
    theirs, their_report = tmp_path / "cli.obj", tmp_path / "cli.json"
    cli("generate", str(MODELS / model), "-o", str(theirs), "--report", str(their_report),
        "-q", *cli_flags)
    assert mine.read_bytes() == theirs.read_bytes()
    assert without_run_keys(json.loads(report.read_text())) == without_run_keys(
        json.loads(their_report.read_text()))
    # The report's text, apart from the names and clocks, is the same bytes: same keys, same
    # order, same digits.
    def text(path: Path) -> str:
        d = json.loads(path.read_text())
        for k in RUN_KEYS:
            d[k] = None
        return json.dumps(d)
    assert text(report) == text(their_report)
    assert cage.report["passed"] and len(cage.vertices) == cage.report["metrics"]["cage_vertices"]
    assert cage.obbs["boxes"], "the boxes file has the leaf boxes"


def test_arrays_as_people_pass_them_give_the_same_cage() -> None:
    V, F = obbcage.read_mesh(MODELS / "homer.off")
    want = obbcage.generate(V, F, max_vertices=30, threads=1)

    class Tensor:  # anything with __array__, as a torch tensor on the CPU
        def __init__(self, a: np.ndarray) -> None:
            self.a = a

        def __array__(self, dtype=None, copy=None):  # noqa: ANN001
            return self.a if dtype is None else self.a.astype(dtype)

    for v, f in [
        (V, F.astype(np.int32)),
        (np.asfortranarray(V), F.astype(np.uint32)),
        (V.tolist(), F.tolist()),
        (Tensor(V), Tensor(F)),
    ]:
        got = obbcage.generate(v, f, max_vertices=30, threads=1)
        assert np.array_equal(got.vertices, want.vertices)
        assert np.array_equal(got.faces, want.faces)
    # float32 vertices are a model of their own, rounded: still a verified cage.
    assert obbcage.generate(V.astype(np.float32), F, max_vertices=30).passed


def cli_message(tmp_path: Path, off_text: str) -> str:
    path = tmp_path / "bad.off"
    path.write_text(off_text)
    out = cli("generate", str(path), "-o", str(tmp_path / "x.obj"), check=False)
    assert out.returncode == 2, out.stderr
    return out.stderr.strip()


def off(vertices: np.ndarray, faces: np.ndarray) -> str:
    lines = ["OFF", f"{len(vertices)} {len(faces)} 0"]
    lines += [" ".join(repr(float(c)) if np.isfinite(c) else str(c).lower() for c in v)
              for v in vertices]
    lines += ["3 " + " ".join(str(int(i)) for i in f) for f in faces]
    return "\n".join(lines) + "\n"


def test_bad_input_raises_input_error_with_the_command_lines_message(tmp_path: Path) -> None:
    V, F = obbcage.read_mesh(MODELS / "homer.off")
    V, F = V[:200].copy(), F[F.max(axis=1) < 200].copy()
    nan = V.copy()
    nan[7, 1] = np.nan
    out_of_range = F.copy()
    out_of_range[3, 2] = 200
    # The message the command line gives for the same data in a file (after its line number).
    for v, f, name in [(nan, F, "vertices"), (V, out_of_range, "faces")]:
        before = (v.copy(), f.copy())
        with pytest.raises(obbcage.InputError) as e:
            obbcage.generate(v, f)
        assert isinstance(e.value, ValueError) and isinstance(e.value, obbcage.Error)
        said = str(e.value)
        assert said.startswith(name + ": ")
        assert said[len(name) + 2:] in cli_message(tmp_path, off(v, f))
        assert np.array_equal(v, before[0], equal_nan=True) and np.array_equal(f, before[1])
    negative = F.copy()
    negative[0, 0] = -1
    with pytest.raises(obbcage.InputError, match="face 0 refers to vertex -1"):
        obbcage.generate(V, negative)
    for v, f, says in [
        (V[:, :2], F, r"vertices: expected an \(n, 3\) array, got shape \(200, 2\)"),
        (V.ravel(), F, r"expected an \(n, 3\) array"),
        (V, F.astype(np.float64), "expected an \\(m, 3\\) array of integer indices"),
        (V, F[:, :2], r"faces: expected an \(m, 3\) array of triangles"),
        ([["a", "b", "c"]], None, "expected an \\(n, 3\\) array of numbers"),
    ]:
        with pytest.raises(obbcage.InputError, match=says):
            obbcage.generate(v, f)
    inf = V.copy()
    inf[0, 0] = np.inf
    for call, says in [
        (lambda: obbcage.generate(inf, F), "vertices: vertex 0 has a non-finite coordinate"),
        (lambda: obbcage.generate(np.zeros((0, 3)), None), "vertices: the file holds no vertices"),
        (lambda: obbcage.generate(V, np.zeros((5, 0), dtype=np.int64)), "faces: expected an"),
        (lambda: obbcage.check(V, F, V, out_of_range), "cage_faces: face 3 refers to vertex 200"),
        (lambda: obbcage.check(nan, F, V, F), "vertices: vertex 7 has a non-finite"),
        (lambda: obbcage.check(V, F, V, np.zeros((0, 3), dtype=np.int64)), "the cage has no faces"),
        (lambda: obbcage.bind(V, nan, F), "cage_vertices: vertex 7 has a non-finite"),
        (lambda: obbcage.bind(V, V, out_of_range), "cage_faces: face 3 refers to vertex 200"),
        (lambda: obbcage.write_mesh(tmp_path / "x.abc", V, F), "expected .obj, .off, .ply, .stl, .glb or .gltf"),
        (lambda: obbcage.write_mesh(tmp_path / "x.obj", V, out_of_range), "faces: face 3"),
        (lambda: obbcage.generate(V, F, profile=3), "profile 3: expected"),  # type: ignore[arg-type]
        (lambda: obbcage.generate(V, F, min_clearance=float("nan")), "Out of range float"),
        (lambda: obbcage.generate(V, F, min_clearance="a"), "min_clearance 'a': expected a number"),  # type: ignore[arg-type]
        (lambda: obbcage.generate(V, F, params={"profile": "paper"}), "profile: the profile is"),
    ]:
        with pytest.raises(obbcage.InputError, match=says):
            call()
    assert not (tmp_path / "x.abc").exists() and not (tmp_path / "x.obj").exists()
    with pytest.raises(obbcage.InputError, match="unknown field `etta`"):
        obbcage.generate(V, F, params={"tree": {"etta": 0.8}})
    with pytest.raises(obbcage.InputError, match="profile \"best\""):
        obbcage.generate(V, F, profile="best")
    with pytest.raises(obbcage.InputError, match="cannot read file"):
        obbcage.read_mesh(tmp_path / "missing.obj")
    with pytest.raises(obbcage.InputError, match="coords"):
        obbcage.bind(V, V, F, coords="harmonic")


def test_params_are_any_cage_params_field() -> None:
    V, F = obbcage.read_mesh(MODELS / "homer.off")
    defaults = obbcage.default_params()
    assert defaults["tree"]["eta"] == 0.75 and obbcage.default_params("paper")["profile"] == "paper"
    plain = obbcage.generate(V, F, threads=1)
    looser = obbcage.generate(V, F, threads=1, params={"improve": {"tightening": "off"}})
    assert looser.report["params"]["improve"]["tightening"] == "off"
    assert looser.report["metrics"]["volume_ratio"] > plain.report["metrics"]["volume_ratio"]


def test_the_gil_is_released_while_generating() -> None:
    V, F = obbcage.read_mesh(MODELS / "armadillo.obj")
    counted = [0]
    done = threading.Event()

    def count() -> None:
        while not done.is_set():
            counted[0] += 1

    counter = threading.Thread(target=count)
    counter.start()
    start = time.perf_counter()
    try:
        obbcage.generate(V, F, threads=1)
    finally:
        done.set()
        counter.join()
    seconds = time.perf_counter() - start
    # A pure-Python loop runs only while it holds the GIL: with the GIL held by generate it
    # would count a few switches' worth; released, it counts all along.
    assert counted[0] > 200_000 * seconds, (counted[0], seconds)


def test_progress_hears_each_stage_and_an_exception_in_it_stops_the_run() -> None:
    V, F = obbcage.read_mesh(MODELS / "homer.off")
    heard: list[tuple[str, float]] = []
    obbcage.generate(V, F, progress=lambda s, f: heard.append((s, f)))
    stages = [s for s, f in heard if f == 0.0]
    assert stages == ["voxelize", "tree", "merge", "handles", "union", "improve", "verify"]
    assert heard[-1] == ("verify", 1.0)

    class Stop(Exception):
        pass

    def stop(stage: str, fraction: float) -> None:
        if stage == "union":
            raise Stop(stage)

    with pytest.raises(Stop):
        obbcage.generate(V, F, progress=stop)
    event = threading.Event()
    event.set()
    with pytest.raises(obbcage.Cancelled):
        obbcage.generate(V, F, cancel=event)


def test_a_cancel_event_stops_a_run_on_another_thread() -> None:
    V, F = obbcage.read_mesh(MODELS / "armadillo.obj")
    event, in_union = threading.Event(), threading.Event()
    outcome: list[BaseException] = []

    def heard(stage: str, fraction: float) -> None:
        if stage == "union":
            in_union.set()

    def run() -> None:
        try:
            obbcage.generate(V, F, resolution=96, threads=1, cancel=event, progress=heard)
        except BaseException as e:  # noqa: BLE001 - the test looks at which
            outcome.append(e)

    worker = threading.Thread(target=run)
    worker.start()
    # Set while the run is in its union, whatever the machine's speed.
    assert in_union.wait(timeout=60)
    set_at = time.perf_counter()
    event.set()
    worker.join()
    assert len(outcome) == 1 and isinstance(outcome[0], obbcage.Cancelled), outcome
    assert time.perf_counter() - set_at < 1.0


def test_ctrl_c_stops_a_long_run_within_a_second() -> None:
    V, F = obbcage.read_mesh(MODELS / "armadillo.obj")
    sent = [0.0]
    sender: list[threading.Thread] = []

    def interrupt() -> None:
        sent[0] = time.perf_counter()
        os.kill(os.getpid(), signal.SIGINT)

    def heard(stage: str, fraction: float) -> None:
        # One Ctrl-C, from another thread, once the union has begun, whatever the machine's
        # speed.
        if stage == "union" and not sender:
            sender.append(threading.Thread(target=interrupt))
            sender[0].start()

    with pytest.raises(KeyboardInterrupt):
        obbcage.generate(V, F, threads=1, resolution=96, progress=heard)
    stopped = time.perf_counter()
    sender[0].join()
    assert sent[0] > 0.0, "the run ended before the signal"
    assert stopped - sent[0] < 1.0, f"stopped {stopped - sent[0]:.2f} s after Ctrl-C"


def test_bind_and_apply_equal_the_command_lines_deform(tmp_path: Path) -> None:
    model = MODELS / "homer.off"
    V, F = obbcage.read_mesh(model)
    cage = obbcage.generate(V, F, max_vertices=40)
    cage_path = tmp_path / "cage.obj"
    cage.write(cage_path)
    # A pose: the cage's upper half leant by a shear, as the README does with awk.
    posed = cage.vertices.copy()
    up = posed[:, 1] > 0
    posed[up, 0] += 0.3 * posed[up, 1]
    posed_path = tmp_path / "posed.obj"
    obbcage.write_mesh(posed_path, posed, cage.faces)
    diagonal = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    for coords in ["green", "mvc"]:
        weights = obbcage.bind(V, cage.vertices, cage.faces, faces=F, coords=coords)
        mine = weights.apply(posed)
        out = tmp_path / f"cli.{coords}.off"
        cli("deform", str(model), "--cage", str(cage_path), "--to", str(posed_path), "-o",
            str(out), "--coords", coords, "-q")
        theirs, theirs_faces = obbcage.read_mesh(out)
        assert np.array_equal(theirs_faces, F)
        assert np.abs(mine - theirs).max() <= 1e-12 * diagonal
        assert np.abs(weights.apply(cage.vertices) - V).max() <= 1e-12 * diagonal
    mvc = obbcage.bind(V, cage.vertices, cage.faces, coords="mvc")
    assert np.abs(mvc.matrix() @ posed - mvc.apply(posed)).max() <= 1e-12 * diagonal
    with pytest.raises(obbcage.InputError, match="matrix"):
        obbcage.bind(V, cage.vertices, cage.faces).matrix()
    with pytest.raises(obbcage.InputError, match="posed_cage_vertices"):
        mvc.apply(posed[:-1])


def test_weights_files_pass_between_python_and_the_command_line(tmp_path: Path) -> None:
    model = MODELS / "homer.off"
    V, F = obbcage.read_mesh(model)
    cage = obbcage.generate(V, F, max_vertices=40)
    cage_path, posed_path = tmp_path / "cage.obj", tmp_path / "posed.obj"
    cage.write(cage_path)
    posed = cage.vertices * [1.1, 0.9, 1.0] + [0.0, 0.05, 0.0]
    obbcage.write_mesh(posed_path, posed, cage.faces)
    # Python writes, the command line reads.
    mine = obbcage.bind(V, cage.vertices, cage.faces, faces=F, precision="f32")
    mine.save(tmp_path / "py.weights")
    out = tmp_path / "from-py.off"
    cli("deform", "--weights", str(tmp_path / "py.weights"), "--to", str(posed_path), "-o",
        str(out), "-q")
    V1, F1 = obbcage.read_mesh(out)
    assert np.array_equal(F1, F) and np.abs(V1 - mine.apply(posed)).max() == 0.0
    # The command line writes, Python reads: the same weights, bit for bit.
    cli("bind", str(model), "--cage", str(cage_path), "-o", str(tmp_path / "cli.weights"),
        "--precision", "f32", "-q")
    theirs = obbcage.Weights.load(tmp_path / "cli.weights")
    assert theirs == mine
    assert (tmp_path / "cli.weights").read_bytes() == (tmp_path / "py.weights").read_bytes()
    # Pickling keeps them whole.
    again = pickle.loads(pickle.dumps(theirs))
    assert again == theirs and np.array_equal(again.apply(posed), theirs.apply(posed))


def test_check_gives_the_command_lines_verdict_and_figures(tmp_path: Path) -> None:
    model = MODELS / "bunny.off"
    V, F = obbcage.read_mesh(model)
    cage = obbcage.generate(V, F)
    cage_path = tmp_path / "cage.obj"
    cage.write(cage_path)
    mine = obbcage.check(V, F, cage.vertices, cage.faces)
    theirs = json.loads(cli("check", str(model), str(cage_path), "--json").stdout)
    assert without_run_keys(mine) == without_run_keys(theirs)
    assert mine["passed"]
    # An inward cage fails, with the same failures as the command line names.
    flipped = cage.faces[:, ::-1]
    obbcage.write_mesh(tmp_path / "flipped.obj", cage.vertices, flipped)
    bad = obbcage.check(V, F, cage.vertices, flipped)
    out = cli("check", str(model), str(tmp_path / "flipped.obj"), "--json", check=False)
    assert out.returncode == 1
    assert not bad["passed"] and bad["failures"] == json.loads(out.stdout)["failures"]


def test_an_unverified_cage_is_never_handed_out_as_good() -> None:
    V, F = obbcage.read_mesh(MODELS / "homer.off")
    # A clearance larger than the cage can keep: every repair fails.
    with pytest.raises(obbcage.UnverifiedError) as e:
        obbcage.generate(V, F, min_clearance=10.0, params={"repair": {"attempts": 0}})
    assert e.value.cage is None and e.value.failures
    with pytest.raises(obbcage.UnverifiedError) as kept:
        obbcage.generate(V, F, min_clearance=10.0, params={"repair": {"attempts": 0}},
                         keep_failed=True)
    assert kept.value.cage is not None and not kept.value.cage.passed


def test_the_example_runs(tmp_path: Path) -> None:
    example = ROOT / "python" / "examples" / "pose.py"
    out = subprocess.run([sys.executable, str(example), "--out",
                          str(tmp_path)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    V, F = obbcage.read_mesh(MODELS / "armadillo.obj")
    cage_v, cage_f = obbcage.read_mesh(tmp_path / "cage.obj")
    posed_cage, posed_cage_f = obbcage.read_mesh(tmp_path / "posed.cage.obj")
    assert len(cage_v) <= 100 and np.array_equal(posed_cage_f, cage_f)
    assert obbcage.check(V, F, cage_v, cage_f)["passed"]
    # The model as trimesh wrote it: its vertices in the input's order.
    import trimesh
    posed = np.asarray(trimesh.load(tmp_path / "posed.obj", process=False).vertices)
    model = np.asarray(trimesh.load(MODELS / "armadillo.obj", process=False).vertices)
    assert posed.shape == model.shape
    moved = np.linalg.norm(posed - model, axis=1)
    y = model[:, 1]
    top, bottom = y > y.min() + 0.8 * np.ptp(y), y < y.min() + 0.2 * np.ptp(y)
    diagonal = float(np.linalg.norm(np.ptp(model, axis=0)))
    assert moved[top].mean() > 0.05 * diagonal, "the part above the plane turned"
    assert moved[bottom].max() < 0.1 * moved[top].mean(), "the part far below it stayed"
