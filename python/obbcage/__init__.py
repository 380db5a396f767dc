"""obbcage: automatic cages for cage-based deformation, verified exactly.

A cage is a coarse closed mesh around a dense model; a deformer (Green or mean value
coordinates, Blender's Mesh Deform) moves its few vertices and the model follows. obbcage builds
one by the method of Xian, Lin and Gao (2012) and checks it exactly: closed, oriented 2-manifold,
no self-intersection, the model strictly inside.

    import obbcage, trimesh
    mesh = trimesh.load("bunny.obj")
    cage = obbcage.generate(mesh.vertices, mesh.faces, max_vertices=100)
    weights = obbcage.bind(mesh.vertices, cage.vertices, cage.faces)
    posed = weights.apply(cage.vertices + [0.0, 0.1, 0.0])

Arrays may be numpy arrays of any float or integer type and order, lists, or anything with
``__array__`` (a trimesh mesh's ``.vertices``, a torch tensor on the CPU). They are never
modified. Every call that computes releases the GIL and reports to
``progress(stage, fraction)``; ``generate`` and ``generate_levels`` stop within one step on
Ctrl-C (``KeyboardInterrupt``) or once ``cancel.is_set()`` (a ``threading.Event``, say) is true
(``Cancelled``); ``bind`` and ``check`` raise either when they end.
"""

from __future__ import annotations

import json
import os
from typing import Any, Callable, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

from . import _obbcage
from ._errors import Cancelled, Error, InputError, UnverifiedError

__all__ = [
    "Cage",
    "Cancelled",
    "Error",
    "InputError",
    "UnverifiedError",
    "Weights",
    "bind",
    "check",
    "default_params",
    "generate",
    "generate_levels",
    "read_mesh",
    "write_mesh",
]

__version__: str = _obbcage.__version__

ArrayLike = npt.ArrayLike
Progress = Callable[[str, float], Any]
PathLike = Union[str, "os.PathLike[str]"]


class Cage:
    """A verified cage, as ``obbcage generate`` writes it.

    ``vertices`` is (n, 3) float64, ``faces`` (m, 3) int64 (outward triangles), ``report`` the
    dict of ``generate --report`` (its ``input`` and ``output`` are None), ``report_json`` the
    same as its file has it, and ``obbs`` the dict of ``generate --obbs FILE.json`` (the boxes,
    the tree and which box made each cage vertex).
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, report_json: str,
                 obbs_json: str) -> None:
        self.vertices: np.ndarray = vertices
        self.faces: np.ndarray = faces
        self.report_json: str = report_json
        self.report: dict[str, Any] = json.loads(report_json)
        self._obbs_json = obbs_json
        self._obbs: Optional[dict[str, Any]] = None

    @property
    def obbs(self) -> dict[str, Any]:
        """The boxes, the solids of the union, the tree and the provenance of each vertex."""
        if self._obbs is None:
            self._obbs = json.loads(self._obbs_json)
        return self._obbs

    @property
    def passed(self) -> bool:
        """Whether the cage passed every exact check (always true for a returned cage)."""
        return bool(self.report["passed"])

    def write(self, path: PathLike, *, report: Optional[PathLike] = None) -> None:
        """Writes the cage to ``path`` (.obj, .off, .ply, .stl, .glb or .gltf, atomically), and the report
        to ``report`` (a .json file) when given."""
        write_mesh(path, self.vertices, self.faces)
        if report is not None:
            with open(report, "w", encoding="utf-8") as f:
                f.write(self.report_json)

    def __repr__(self) -> str:
        m = self.report["metrics"]
        return (f"<obbcage.Cage {len(self.vertices)} vertices, {len(self.faces)} triangles, "
                f"volume ratio {m['volume_ratio']}>")


class Weights:
    """The weights binding one model to one rest cage (``obbcage.bind``): one row per model
    vertex. Pickles, and saves to the file ``obbcage deform --weights`` reads."""

    def __init__(self, native: "_obbcage.Weights") -> None:
        self._native = native

    def apply(self, posed_cage_vertices: ArrayLike) -> np.ndarray:
        """The model's (n, 3) positions for the cage posed at ``posed_cage_vertices``: the
        rest cage's vertices moved, in its order."""
        return self._native.apply(_vertices("posed_cage_vertices", posed_cage_vertices))

    def matrix(self) -> np.ndarray:
        """Mean value coordinates only: the dense (n, k) matrix, so that the posed model is
        ``matrix @ posed_cage_vertices``."""
        return self._native.matrix()

    def save(self, path: PathLike) -> None:
        """Writes the weights file (``obbcage deform --weights FILE`` reads it)."""
        self._native.save(os.fspath(path))

    @staticmethod
    def load(path: PathLike) -> "Weights":
        """Reads a weights file written by ``obbcage bind`` or ``Weights.save``."""
        return Weights(_obbcage.Weights.load(os.fspath(path)))

    def to_bytes(self) -> bytes:
        """The weights file's bytes."""
        return self._native.to_bytes()

    @staticmethod
    def from_bytes(data: bytes) -> "Weights":
        """Weights from a weights file's bytes."""
        return Weights(_obbcage.Weights.from_bytes(bytes(data)))

    def __reduce__(self) -> tuple[Any, tuple[bytes]]:
        return (Weights.from_bytes, (self.to_bytes(),))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Weights) and self._native == other._native

    __hash__ = None  # type: ignore[assignment]

    @property
    def coords(self) -> str:
        """"green" or "mvc"."""
        return self._native.coords

    @property
    def precision(self) -> str:
        """"f64" or "f32"."""
        return self._native.precision

    @property
    def model_vertices(self) -> int:
        """Model vertices: the rows."""
        return self._native.model_vertices

    @property
    def cage_vertices(self) -> np.ndarray:
        """The rest cage's (k, 3) vertices."""
        return self._native.cage_vertices

    @property
    def cage_faces(self) -> np.ndarray:
        """The rest cage's (m, 3) triangles."""
        return self._native.cage_faces

    @property
    def outside(self) -> int:
        """Mean value coordinates only: model vertices outside the rest cage."""
        return self._native.outside

    def __repr__(self) -> str:
        return repr(self._native)


def _vertices(name: str, value: ArrayLike) -> np.ndarray:
    """An (n, 3) float64 C-order array of ``value``, or InputError."""
    try:
        array = np.asarray(value)
    except Exception as e:  # noqa: BLE001 - anything numpy cannot read is bad input
        raise InputError(f"{name}: not an array of numbers ({e})") from None
    if array.dtype.kind not in "fiu":
        raise InputError(f"{name}: expected an (n, 3) array of numbers, got dtype {array.dtype}")
    if array.ndim != 2 or array.shape[1] != 3:
        raise InputError(f"{name}: expected an (n, 3) array, got shape {array.shape}")
    return np.ascontiguousarray(array, dtype=np.float64)


def _faces(name: str, value: ArrayLike) -> np.ndarray:
    """An (m, 3) int64 C-order array of ``value``, or InputError; the indices are checked
    against the vertices in the native module, with the readers' message."""
    try:
        array = np.asarray(value)
    except Exception as e:  # noqa: BLE001
        raise InputError(f"{name}: not an array of indices ({e})") from None
    if array.shape in ((0,), (0, 3)):
        return np.zeros((0, 3), dtype=np.int64)
    if array.dtype.kind not in "iu":
        raise InputError(f"{name}: expected an (m, 3) array of integer indices, "
                         f"got dtype {array.dtype}")
    if array.ndim != 2 or array.shape[1] != 3:
        raise InputError(f"{name}: expected an (m, 3) array of triangles, got shape {array.shape}")
    if array.dtype.kind == "u" and int(array.max()) > np.iinfo(np.int64).max:
        raise InputError(f"{name}: index {int(array.max())} is out of range")
    return np.ascontiguousarray(array, dtype=np.int64)


def _options(profile: str, max_vertices: Optional[int], min_vertices: Optional[int],
             resolution: Optional[int], voxel_size: Union[float, str, None],
             min_clearance: Optional[float], threads: Optional[int],
             params: Optional[dict[str, Any]]) -> str:
    def whole(name: str, v: Optional[int]) -> Optional[int]:
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise InputError(f"{name} {v!r}: expected a whole number")
        return int(v)

    def number(name: str, v: Optional[float]) -> Optional[float]:
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise InputError(f"{name} {v!r}: expected a number")
        return float(v)

    if params is not None and not isinstance(params, dict):
        raise InputError(f"params: expected a dict of CageParams fields, got {type(params).__name__}")
    if voxel_size is not None and not isinstance(voxel_size, str):
        voxel_size = number("voxel_size", voxel_size)
    options = {
        "profile": profile,
        "max_vertices": whole("max_vertices", max_vertices),
        "min_vertices": whole("min_vertices", min_vertices),
        "resolution": whole("resolution", resolution),
        "voxel_size": voxel_size,
        "min_clearance": number("min_clearance", min_clearance),
        "threads": whole("threads", threads),
        "params": params,
    }
    try:
        # No NaN or infinity: JSON has none, and no parameter takes one.
        return json.dumps(options, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise InputError(f"params or keywords: {e}") from None


def _cage(parts: tuple[Any, ...], keep_failed: bool, what: str = "") -> Cage:
    vertices, faces, report_json, obbs_json, failed = parts
    cage = Cage(vertices, faces, report_json, obbs_json)
    if failed is not None:
        message, failures = failed
        raise UnverifiedError(what + message, failures, cage if keep_failed else None)
    return cage


def generate(vertices: ArrayLike, faces: Optional[ArrayLike] = None, *,
             profile: str = "ours", max_vertices: Optional[int] = None,
             min_vertices: Optional[int] = None, resolution: Optional[int] = None,
             voxel_size: Union[float, str, None] = None, min_clearance: Optional[float] = None,
             threads: Optional[int] = None, progress: Optional[Progress] = None,
             params: Optional[dict[str, Any]] = None, keep_failed: bool = False,
             cancel: Any = None) -> Cage:
    """A verified cage of the model (``obbcage generate``): the same cage, byte for byte, as
    the command line makes of the same mesh in a file.

    ``faces=None`` means a point cloud. The keywords are the command line's flags:
    ``profile`` "ours" (the default, this project's best) or "paper" (the paper's method);
    ``max_vertices``/``min_vertices`` the budget; ``resolution`` cells along the longest side
    (default 48) or ``voxel_size`` in model units (or "min-vertex-distance", the paper's);
    ``min_clearance`` in model units; ``threads`` 1 or 2 (default 2 on two cores; the cage is
    the same). ``params`` is a dict of any ``CageParams`` field by stage, as the report's
    ``params`` shows them (``{"tree": {"eta": 0.8}}``), applied before the keywords.
    Raises InputError for bad input, UnverifiedError for a cage that failed its checks
    (carrying it with ``keep_failed=True``).
    """
    v = _vertices("vertices", vertices)
    f = None if faces is None else _faces("faces", faces)
    options = _options(profile, max_vertices, min_vertices, resolution, voxel_size,
                       min_clearance, threads, params)
    return _cage(_obbcage.generate(v, f, options, progress, cancel), keep_failed)


def generate_levels(vertices: ArrayLike, faces: Optional[ArrayLike] = None,
                    levels: Sequence[tuple[float, float]] = ((0.75, 0.3), (0.8, 0.6)), *,
                    profile: str = "ours", max_vertices: Optional[int] = None,
                    min_vertices: Optional[int] = None, resolution: Optional[int] = None,
                    voxel_size: Union[float, str, None] = None,
                    min_clearance: Optional[float] = None, threads: Optional[int] = None,
                    progress: Optional[Progress] = None,
                    params: Optional[dict[str, Any]] = None, keep_failed: bool = False,
                    cancel: Any = None) -> list[Cage]:
    """Hierarchical cages from one voxelization (paper 3.5, ``generate --levels``): one Cage
    per ``(eta, varsigma)`` pair of ``levels``, coarse to fine as given. The keywords are
    those of ``generate``. A level that fails its checks raises UnverifiedError naming it.
    """
    v = _vertices("vertices", vertices)
    f = None if faces is None else _faces("faces", faces)
    pairs = []
    for level in levels:
        try:
            eta, varsigma = level
            pairs.append((float(eta), float(varsigma)))
        except (TypeError, ValueError):
            raise InputError(f"levels: {level!r} is not one (eta, varsigma) pair") from None
    if not pairs:
        raise InputError("levels: no level given")
    options = _options(profile, max_vertices, min_vertices, resolution, voxel_size,
                       min_clearance, threads, params)
    made = _obbcage.generate_levels(v, f, options, pairs, progress, cancel)
    return [_cage(parts, keep_failed, f"level {k} (eta {eta}, varsigma {varsigma}): ")
            for k, (parts, (eta, varsigma)) in enumerate(zip(made, pairs))]


def check(vertices: ArrayLike, faces: ArrayLike, cage_vertices: ArrayLike,
          cage_faces: ArrayLike, *, min_clearance: float = 0.0, hausdorff: bool = False,
          progress: Optional[Progress] = None, cancel: Any = None) -> dict[str, Any]:
    """Judges any cage against its model (``obbcage check --json``): the same figures and
    verdict. The dict's ``passed`` is the verdict, ``failures`` says which checks failed,
    ``verification.diagnosis`` where; ``input`` and ``output`` are None.
    """
    v, f = _vertices("vertices", vertices), _faces("faces", faces)
    cv, cf = _vertices("cage_vertices", cage_vertices), _faces("cage_faces", cage_faces)
    text = _obbcage.check(v, f, cv, cf, float(min_clearance), bool(hausdorff), progress, cancel)
    result: dict[str, Any] = json.loads(text)
    return result


def bind(vertices: ArrayLike, cage_vertices: ArrayLike, cage_faces: ArrayLike, *,
         faces: Optional[ArrayLike] = None, coords: str = "green", precision: str = "f64",
         progress: Optional[Progress] = None, cancel: Any = None) -> Weights:
    """Binds the model's vertices to the rest cage once (``obbcage bind``, paper section 4).

    ``coords`` "green" (Green coordinates, the paper's: the model must be strictly inside) or
    "mvc" (mean value coordinates, defined outside too); ``precision`` "f64" or "f32". The rows
    follow ``vertices`` as given (no welding). ``faces`` are kept in the weights file so that
    ``obbcage deform --weights`` writes the mesh. ``Weights.apply(posed_cage_vertices)`` then
    gives the model for each pose of the cage.
    """
    v = _vertices("vertices", vertices)
    f = None if faces is None else _faces("faces", faces)
    cv, cf = _vertices("cage_vertices", cage_vertices), _faces("cage_faces", cage_faces)
    return Weights(_obbcage.bind(v, f, cv, cf, coords, precision, progress, cancel))


def read_mesh(path: PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Reads an OBJ, OFF, PLY, STL or XYZ file as the command line does, welding bit-identical
    vertices: (vertices (n, 3) float64, faces (m, 3) int64)."""
    return _obbcage.read_mesh(os.fspath(path))


def write_mesh(path: PathLike, vertices: ArrayLike, faces: ArrayLike) -> None:
    """Writes a mesh as the command line does (atomically, the format from the extension)."""
    v, f = _vertices("vertices", vertices), _faces("faces", faces)
    _obbcage.write_mesh(os.fspath(path), v, f)


def default_params(profile: str = "ours") -> dict[str, Any]:
    """Every ``CageParams`` field of a profile, by stage: the shape ``params=`` takes."""
    result: dict[str, Any] = json.loads(_obbcage.default_params(profile))
    return result
