//! `obbcage._obbcage`: the native half of the Python module. It takes arrays that
//! `obbcage/__init__.py` has already shaped ((n, 3) float64 and int64, C order), runs the
//! library with the GIL released, and hands back arrays, the report's JSON and errors of the
//! classes in `obbcage/_errors.py`. Every message is the command line's.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use obbcage::io::{self, ParseError};
use obbcage::report::{self, CheckReport, Report};
use obbcage::stages::voxel::VoxelSize;
use obbcage::{
    check, generate_cage, generate_levels, Cage as LibCage, CageParams, Cancel, Control,
    Coordinates, DeformParams, Error, Execution, Mesh, Precision, VerifyParams, Weights,
};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use serde_json::Value;
use std::path::PathBuf;
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The names of the model's and the cage's arrays, as the messages give them.
const MODEL: (&str, &str) = ("vertices", "faces");
const CAGE: (&str, &str) = ("cage_vertices", "cage_faces");

/// How often a waiting call looks at Ctrl-C and at the caller's cancel object.
const POLL: Duration = Duration::from_millis(50);

/// The exception of class `name` in `obbcage._errors`, with `message`.
fn error(py: Python<'_>, name: &str, message: impl Into<String>) -> PyErr {
    let class = py
        .import("obbcage._errors")
        .and_then(|m| m.getattr(name))
        .expect("obbcage._errors defines every error class");
    PyErr::from_value(
        class
            .call1((message.into(),))
            .expect("an error class takes its message"),
    )
}

fn input_error(py: Python<'_>, message: impl Into<String>) -> PyErr {
    error(py, "InputError", message)
}

/// A library error as the module raises it: bad input as `InputError`, a cancelled run as
/// `Cancelled`, anything else as `Error`.
fn library_error(py: Python<'_>, e: &Error) -> PyErr {
    match e {
        Error::Cancelled => error(py, "Cancelled", e.to_string()),
        e if e.is_input_error() => input_error(py, e.to_string()),
        e => error(py, "Error", e.to_string()),
    }
}

/// The rows of an (n, 3) float64 array.
fn points(array: &PyReadonlyArray2<'_, f64>) -> Vec<[f64; 3]> {
    array
        .as_array()
        .rows()
        .into_iter()
        .map(|r| [r[0], r[1], r[2]])
        .collect()
}

/// The rows of an (m, 3) int64 array of indices into `count` vertices, each checked as the
/// readers check a file's faces.
fn triangles(array: &PyReadonlyArray2<'_, i64>, count: usize) -> Result<Vec<[u32; 3]>, ParseError> {
    array
        .as_array()
        .rows()
        .into_iter()
        .enumerate()
        .map(|(face, r)| {
            let index = |v: i64| {
                u32::try_from(v)
                    .ok()
                    .filter(|&i| (i as usize) < count)
                    .ok_or(ParseError::IndexOutOfRange {
                        line: None,
                        face,
                        vertex: v,
                        count,
                    })
            };
            Ok([index(r[0])?, index(r[1])?, index(r[2])?])
        })
        .collect()
}

/// The checks of [`io::weld`] without the welding: for arrays whose rows must stay as they are
/// (a model to bind, a cage to pose).
fn unwelded(positions: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Result<Mesh, ParseError> {
    Mesh::new(positions, triangles).map_err(ParseError::from)
}

/// A mesh from the arrays, welded as a file of them would be (`weld`) or as given.
fn mesh(
    py: Python<'_>,
    (what, what_faces): (&str, &str),
    vertices: &PyReadonlyArray2<'_, f64>,
    faces: Option<&PyReadonlyArray2<'_, i64>>,
    weld: bool,
) -> PyResult<Mesh> {
    let positions = points(vertices);
    let bad = |e: ParseError| {
        let name = match e {
            ParseError::IndexOutOfRange { .. } => what_faces,
            _ => what,
        };
        input_error(py, format!("{name}: {e}"))
    };
    let tris = match faces {
        Some(f) => triangles(f, positions.len()).map_err(bad)?,
        None => Vec::new(),
    };
    if weld {
        io::weld(positions, tris).map_err(bad)
    } else {
        unwelded(positions, tris).map_err(bad)
    }
}

fn vertices_array<'py>(py: Python<'py>, mesh: &Mesh) -> Bound<'py, PyArray2<f64>> {
    let flat = mesh.flat_positions().to_vec();
    Array2::from_shape_vec((flat.len() / 3, 3), flat)
        .expect("three coordinates a vertex")
        .into_pyarray(py)
}

fn faces_array<'py>(py: Python<'py>, mesh: &Mesh) -> Bound<'py, PyArray2<i64>> {
    let flat: Vec<i64> = mesh
        .flat_triangles()
        .iter()
        .map(|&i| i64::from(i))
        .collect();
    Array2::from_shape_vec((flat.len() / 3, 3), flat)
        .expect("three corners a triangle")
        .into_pyarray(py)
}

/// Runs `job` on a thread of its own with the GIL released, while this thread hands its
/// progress to `progress` and watches for Ctrl-C and `cancel.is_set()`. Either, or an
/// exception from `progress`, cancels the job; the call then raises it once the job has
/// stopped (at its next check).
fn detached<T: Send>(
    py: Python<'_>,
    progress: Option<&Bound<'_, PyAny>>,
    cancel: Option<&Bound<'_, PyAny>>,
    job: impl FnOnce(Control) -> T + Send,
) -> PyResult<T> {
    let token = Cancel::new();
    let (tx, rx) = mpsc::channel::<(String, f64)>();
    let control = Control {
        cancel: Some(token.clone()),
        progress: Some(Arc::new(move |stage: &str, fraction: f64| {
            // The receiver outlives the job; a failed send only means nobody listens.
            let _ = tx.send((stage.to_string(), fraction));
        })),
    };
    // Only this thread receives; the lock makes the receiver a value `detach` may carry.
    let rx = Mutex::new(rx);
    let mut raised: Option<PyErr> = None;
    let out = std::thread::scope(|scope| {
        let worker = scope.spawn(move || job(control));
        loop {
            let message = py.detach(|| rx.lock().expect("one receiver").recv_timeout(POLL));
            match message {
                Ok((stage, fraction)) => {
                    if let (Some(p), None) = (progress, &raised) {
                        if let Err(e) = p.call1((stage, fraction)) {
                            raised = Some(e);
                        }
                    }
                }
                // The job has ended once it has finished and its messages are read.
                Err(mpsc::RecvTimeoutError::Timeout) if worker.is_finished() => break,
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
            if raised.is_none() {
                if let Err(e) = py.check_signals() {
                    raised = Some(e);
                }
            }
            if let (Some(c), None) = (cancel, &raised) {
                match c.call_method0("is_set").and_then(|v| v.is_truthy()) {
                    Ok(true) => raised = Some(error(py, "Cancelled", "cancelled")),
                    Ok(false) => {}
                    Err(e) => raised = Some(e),
                }
            }
            if raised.is_some() {
                token.cancel();
            }
        }
        worker.join()
    });
    match (raised, out) {
        (Some(e), _) => Err(e),
        (None, Ok(out)) => Ok(out),
        // A bug, not the input's fault: an `Error` with the panic's message, not a traceback
        // through Rust.
        (None, Err(panic)) => {
            let message = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic".into());
            Err(error(py, "Error", format!("internal error: {message}")))
        }
    }
}

/// The parameters the keywords of `obbcage.generate` ask for: the profile's, then `params` (a
/// dict of any `CageParams` field), then each keyword given, as the command line's flags.
fn cage_params(py: Python<'_>, options: &str) -> PyResult<CageParams> {
    let bad = |m: String| input_error(py, m);
    let options: Value = serde_json::from_str(options).map_err(|e| bad(format!("options: {e}")))?;
    let get = |key: &str| options.get(key).filter(|v| !v.is_null());
    let mut p = match get("profile") {
        None => CageParams::ours(),
        Some(Value::String(name)) if name == "ours" => CageParams::ours(),
        Some(Value::String(name)) if name == "paper" => CageParams::paper(),
        Some(other) => {
            return Err(bad(format!(
                "profile {other}: expected \"ours\" or \"paper\""
            )))
        }
    };
    if let Some(over) = get("params") {
        p = p.with_overrides(over).map_err(|e| bad(e.to_string()))?;
    }
    let count = |key: &str| -> PyResult<Option<u32>> {
        get(key)
            .map(|v| {
                v.as_u64()
                    .and_then(|n| u32::try_from(n).ok())
                    .ok_or_else(|| bad(format!("{key} {v}: expected a whole number >= 0")))
            })
            .transpose()
    };
    let number = |key: &str| -> PyResult<Option<f64>> {
        get(key)
            .map(|v| {
                v.as_f64()
                    .ok_or_else(|| bad(format!("{key} {v}: expected a number")))
            })
            .transpose()
    };
    if let Some(n) = count("resolution")? {
        p.voxel.size = VoxelSize::Resolution(n);
    }
    match get("voxel_size") {
        None => {}
        Some(Value::String(s)) if s == "min-vertex-distance" => {
            p.voxel.size = VoxelSize::MinVertexDistance
        }
        Some(v) => {
            p.voxel.size = VoxelSize::ModelUnits(v.as_f64().ok_or_else(|| {
                bad(format!(
                    "voxel_size {v}: expected a number or \"min-vertex-distance\""
                ))
            })?)
        }
    }
    if let Some(n) = count("max_vertices")? {
        p.improve.max_vertices = Some(n);
    }
    if let Some(n) = count("min_vertices")? {
        p.improve.min_vertices = Some(n);
    }
    if let Some(c) = number("min_clearance")? {
        p.verify.min_clearance_model_units = c;
    }
    p.execution.threads = match count("threads")? {
        Some(n) => n,
        // As the command line: two where the machine has two cores or more.
        None => Execution::default_threads(),
    };
    Ok(p)
}

/// A mesh as the module hands it out: (n, 3) float64 vertices and (m, 3) int64 faces.
type MeshArrays<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>);

/// One cage as `obbcage.Cage` is made of it: vertices, faces, the report's JSON, the boxes'
/// JSON, and for a cage that failed, the command line's message and the failed checks.
type CageParts<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<i64>>,
    String,
    String,
    Option<(String, Vec<String>)>,
);

fn cage_parts<'py>(
    py: Python<'py>,
    cage: &LibCage,
    params: &CageParams,
    failed: Option<String>,
) -> CageParts<'py> {
    (
        vertices_array(py, &cage.mesh),
        faces_array(py, &cage.mesh),
        report::to_json(&Report::new(cage, params, None, None)),
        report::obbs_json(cage),
        failed.map(|message| (message, cage.verification.failures())),
    )
}

/// What a run gave: a cage (verified or not), or an error to raise.
fn outcome<'py>(
    py: Python<'py>,
    result: Result<LibCage, Error>,
    params: &CageParams,
) -> PyResult<CageParts<'py>> {
    match result {
        Ok(cage) => Ok(cage_parts(py, &cage, params, None)),
        Err(e @ Error::Unverified { .. }) => {
            let message = e.to_string();
            let Error::Unverified { cage, .. } = e else {
                unreachable!("matched above")
            };
            Ok(cage_parts(py, &cage, params, Some(message)))
        }
        Err(e) => Err(library_error(py, &e)),
    }
}

/// generate(vertices, faces, options, progress, cancel) -> (V, F, report, obbs, passed, failures)
#[pyfunction]
#[pyo3(signature = (vertices, faces, options, progress=None, cancel=None))]
fn generate<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    faces: Option<PyReadonlyArray2<'py, i64>>,
    options: &str,
    progress: Option<Bound<'py, PyAny>>,
    cancel: Option<Bound<'py, PyAny>>,
) -> PyResult<CageParts<'py>> {
    let model = mesh(py, MODEL, &vertices, faces.as_ref(), true)?;
    let params = cage_params(py, options)?;
    let result = detached(py, progress.as_ref(), cancel.as_ref(), |control| {
        let mut watched = params.clone();
        watched.execution.control = control;
        generate_cage(&model, &watched)
    })?;
    outcome(py, result, &params)
}

/// generate_levels(vertices, faces, options, levels, progress, cancel) -> [parts or error text]
#[pyfunction]
#[pyo3(name = "generate_levels", signature = (vertices, faces, options, levels, progress=None, cancel=None))]
fn levels<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    faces: Option<PyReadonlyArray2<'py, i64>>,
    options: &str,
    levels: Vec<(f64, f64)>,
    progress: Option<Bound<'py, PyAny>>,
    cancel: Option<Bound<'py, PyAny>>,
) -> PyResult<Vec<CageParts<'py>>> {
    let model = mesh(py, MODEL, &vertices, faces.as_ref(), true)?;
    let params = cage_params(py, options)?;
    let results = detached(py, progress.as_ref(), cancel.as_ref(), |control| {
        let mut watched = params.clone();
        watched.execution.control = control;
        generate_levels(&model, &watched, &levels).map(|run| run.cages)
    })?
    .map_err(|e| library_error(py, &e))?;
    results
        .into_iter()
        .zip(&levels)
        .map(|(result, &level)| outcome(py, result, &params.with_level(level)))
        .collect()
}

/// check(vertices, faces, cage_vertices, cage_faces, min_clearance, hausdorff) -> report JSON
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(name = "check", signature = (vertices, faces, cage_vertices, cage_faces, min_clearance, hausdorff, progress=None, cancel=None))]
fn check_cage<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    faces: PyReadonlyArray2<'py, i64>,
    cage_vertices: PyReadonlyArray2<'py, f64>,
    cage_faces: PyReadonlyArray2<'py, i64>,
    min_clearance: f64,
    hausdorff: bool,
    progress: Option<Bound<'py, PyAny>>,
    cancel: Option<Bound<'py, PyAny>>,
) -> PyResult<String> {
    let start = std::time::Instant::now();
    let params = VerifyParams {
        min_clearance_model_units: min_clearance,
        gaps: Default::default(),
        hausdorff,
    };
    params
        .validate()
        .map_err(|e| input_error(py, format!("min_clearance: {e}")))?;
    let model = mesh(py, MODEL, &vertices, Some(&faces), true)?;
    let cage = mesh(py, CAGE, &cage_vertices, Some(&cage_faces), true)?;
    if cage.is_point_cloud() {
        return Err(input_error(
            py,
            "cage: the cage has no faces; a cage is a closed triangle or polygon surface",
        ));
    }
    let (checked, seconds) = detached(py, progress.as_ref(), cancel.as_ref(), |control| {
        control.report("verify", 0.0);
        let t = std::time::Instant::now();
        let checked = check::check(&cage, &model, &params);
        control.report("verify", 1.0);
        (checked, t.elapsed().as_secs_f64())
    })?;
    let checked = checked.map_err(|e| library_error(py, &e))?;
    let total = start.elapsed().as_secs_f64();
    let report = CheckReport::new(&checked, &params, None, None, seconds, total);
    Ok(report::to_json(&report))
}

/// read_mesh(path) -> (V, F), read and welded as the command line reads it.
#[pyfunction]
fn read_mesh<'py>(py: Python<'py>, path: PathBuf) -> PyResult<MeshArrays<'py>> {
    let mesh = py
        .detach(|| io::read_mesh(&path))
        .map_err(|e| input_error(py, e.to_string()))?;
    Ok((vertices_array(py, &mesh), faces_array(py, &mesh)))
}

/// write_mesh(path, V, F): the command line's writer, atomic, the format from the extension.
#[pyfunction]
fn write_mesh<'py>(
    py: Python<'py>,
    path: PathBuf,
    vertices: PyReadonlyArray2<'py, f64>,
    faces: PyReadonlyArray2<'py, i64>,
) -> PyResult<()> {
    let m = mesh(py, MODEL, &vertices, Some(&faces), false)?;
    py.detach(|| io::write_mesh(&path, &m))
        .map_err(|e| match e {
            io::WriteError::UnknownExtension { .. } => input_error(py, e.to_string()),
            e => error(py, "Error", e.to_string()),
        })
}

/// Deformation weights: one model bound to one rest cage (`obbcage.bind`).
#[pyclass(module = "obbcage._obbcage", name = "Weights", frozen)]
struct PyWeights(Weights);

fn deform_error(py: Python<'_>, e: obbcage::DeformError) -> PyErr {
    if e.is_input_error() {
        input_error(py, e.to_string())
    } else {
        error(py, "Error", e.to_string())
    }
}

#[pymethods]
impl PyWeights {
    /// The model's positions for the cage posed at `posed_cage_vertices` ((k, 3) float64, the
    /// rest cage's vertices moved, in its order): an (n, 3) float64 array.
    fn apply<'py>(
        &self,
        py: Python<'py>,
        posed_cage_vertices: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rest = self.0.rest_cage();
        let positions = points(&posed_cage_vertices);
        if positions.len() != rest.positions().len() {
            return Err(input_error(
                py,
                format!(
                    "posed_cage_vertices: {} vertices, but the rest cage has {}: pose the cage by moving its vertices, in its order",
                    positions.len(),
                    rest.positions().len()
                ),
            ));
        }
        let posed = unwelded(positions, rest.triangles().to_vec())
            .map_err(|e| input_error(py, format!("posed_cage_vertices: {e}")))?;
        let model = py
            .detach(|| self.0.apply(&posed))
            .map_err(|e| deform_error(py, e))?;
        Ok(vertices_array(py, &model))
    }

    /// The weights as a dense (n, k) float64 matrix, mean value coordinates only: the posed
    /// model is `matrix @ posed_cage_vertices`.
    fn matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        if self.0.coordinates() != Coordinates::MeanValue {
            return Err(input_error(
                py,
                "matrix: Green coordinates also weigh the posed cage's face normals, so they are no matrix of the vertices; bind with coords=\"mvc\"",
            ));
        }
        let (n, k) = (self.0.model_vertices(), self.0.row_len());
        let mut flat = Vec::with_capacity(n * k);
        for i in 0..n {
            flat.extend(self.0.row(i).expect("a row per model vertex").to_f64());
        }
        Ok(Array2::from_shape_vec((n, k), flat)
            .expect("n rows of k")
            .into_pyarray(py))
    }

    /// Writes the weights file `obbcage deform --weights` reads.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| self.0.write(&path))
            .map_err(|e| deform_error(py, e))
    }

    /// Reads a weights file that `obbcage bind` or `Weights.save` wrote.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyWeights> {
        py.detach(|| Weights::read(&path))
            .map(PyWeights)
            .map_err(|e| deform_error(py, e))
    }

    /// The weights file's bytes.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.0.encode())
    }

    /// Weights from the bytes of a weights file.
    #[staticmethod]
    fn from_bytes(py: Python<'_>, data: &[u8]) -> PyResult<PyWeights> {
        Weights::decode(data)
            .map(PyWeights)
            .map_err(|e| deform_error(py, e))
    }

    /// `"green"` or `"mvc"`.
    #[getter]
    fn coords(&self) -> &'static str {
        self.0.coordinates().name()
    }

    /// `"f64"` or `"f32"`.
    #[getter]
    fn precision(&self) -> &'static str {
        match self.0.precision() {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        }
    }

    /// Model vertices (rows).
    #[getter]
    fn model_vertices(&self) -> usize {
        self.0.model_vertices()
    }

    /// The rest cage's vertices, (k, 3) float64.
    #[getter]
    fn cage_vertices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vertices_array(py, self.0.rest_cage())
    }

    /// The rest cage's triangles, (m, 3) int64.
    #[getter]
    fn cage_faces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        faces_array(py, self.0.rest_cage())
    }

    /// Mean value coordinates only: model vertices outside the rest cage (0 for Green).
    #[getter]
    fn outside(&self) -> usize {
        self.0.outside()
    }

    /// Bytes of weights per model vertex.
    #[getter]
    fn bytes_per_vertex(&self) -> usize {
        self.0.bytes_per_vertex()
    }

    fn __repr__(&self) -> String {
        format!(
            "<obbcage.Weights {} {}: {} model vertices x {} weights>",
            self.coords(),
            self.precision(),
            self.0.model_vertices(),
            self.0.row_len()
        )
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<PyWeights>().is_ok_and(|o| o.get().0 == self.0)
    }
}

/// bind(vertices, faces, cage_vertices, cage_faces, coords, precision) -> Weights
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (vertices, faces, cage_vertices, cage_faces, coords, precision, progress=None, cancel=None))]
fn bind<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    faces: Option<PyReadonlyArray2<'py, i64>>,
    cage_vertices: PyReadonlyArray2<'py, f64>,
    cage_faces: PyReadonlyArray2<'py, i64>,
    coords: &str,
    precision: &str,
    progress: Option<Bound<'py, PyAny>>,
    cancel: Option<Bound<'py, PyAny>>,
) -> PyResult<PyWeights> {
    let coordinates = match coords {
        "green" => Coordinates::Green,
        "mvc" => Coordinates::MeanValue,
        other => {
            return Err(input_error(
                py,
                format!("coords {other:?}: expected \"green\" or \"mvc\""),
            ))
        }
    };
    let precision = match precision {
        "f64" => Precision::F64,
        "f32" => Precision::F32,
        other => {
            return Err(input_error(
                py,
                format!("precision {other:?}: expected \"f64\" or \"f32\""),
            ))
        }
    };
    let model = mesh(py, MODEL, &vertices, faces.as_ref(), false)?;
    let cage = mesh(py, CAGE, &cage_vertices, Some(&cage_faces), false)?;
    let params = DeformParams {
        coordinates,
        precision,
    };
    detached(py, progress.as_ref(), cancel.as_ref(), |control| {
        control.report("bind", 0.0);
        let weights = Weights::bind(&model, &cage, &params);
        control.report("bind", 1.0);
        weights
    })?
    .map(PyWeights)
    .map_err(|e| deform_error(py, e))
}

/// The parameters of a profile as the report's `params` has them, for `obbcage.params()`.
#[pyfunction]
#[pyo3(signature = (profile="ours"))]
fn default_params(py: Python<'_>, profile: &str) -> PyResult<String> {
    let options = serde_json::json!({ "profile": profile, "threads": 1 }).to_string();
    let p = cage_params(py, &options)?;
    Ok(serde_json::to_string(&p).expect("plain data serializes"))
}

#[pymodule]
fn _obbcage(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(generate, m)?)?;
    m.add_function(wrap_pyfunction!(levels, m)?)?;
    m.add_function(wrap_pyfunction!(check_cage, m)?)?;
    m.add_function(wrap_pyfunction!(bind, m)?)?;
    m.add_function(wrap_pyfunction!(read_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(write_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(default_params, m)?)?;
    m.add_class::<PyWeights>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
