//! The machine-readable outputs, the same bytes from every front end (the command line's
//! `--report` and `--json`, the Python module's `Cage.report`): the run report ([`Report`]),
//! the check's ([`CheckReport`]), the hierarchy's ([`LevelsReport`]), the voxel baseline's
//! ([`VoxelReport`]), and the boxes ([`obbs_json`], [`solids_mesh`]). [`to_json`] writes any of
//! them as the files have them: pretty JSON, keys in this order.

use crate::check::CheckedCage;
use crate::obb::Obb;
use crate::stages::merge::Solid;
use crate::stages::metrics::Metrics;
use crate::stages::tree::{Outcome, TreeNode};
use crate::{Cage, CageParams, Mesh, RunInfo, Timings, Verification, VerifyParams};
use serde::Serialize;

/// A report as its file holds it: pretty JSON, two-space indents, keys in field order.
pub fn to_json(report: &impl Serialize) -> String {
    serde_json::to_string_pretty(report).expect("plain data serializes")
}

/// The report of one cage (`generate --report FILE.json`, `--json`).
#[derive(Debug, Serialize)]
pub struct Report<'a> {
    /// The model's file, or `None` for a model handed over in memory.
    pub input: Option<&'a str>,
    /// The cage's file, or `None` when none was written (a cage that failed).
    pub output: Option<&'a str>,
    /// Whether the cage passed every check.
    pub passed: bool,
    /// One phrase per failed check.
    pub failures: Vec<String>,
    /// Every parameter in force, as the library holds them: one object per stage.
    pub params: &'a CageParams,
    /// The figures of the cage (Table 1's and ours).
    pub metrics: &'a Metrics,
    /// The exact checks and what they found.
    pub verification: &'a Verification,
    /// Each stage's wall-clock time.
    pub timings: &'a Timings,
    /// The facts of the run.
    pub info: &'a RunInfo,
}

impl<'a> Report<'a> {
    /// The report of `cage`, made with `params` from the model in `input`, written to `output`.
    pub fn new(
        cage: &'a Cage,
        params: &'a CageParams,
        input: Option<&'a str>,
        output: Option<&'a str>,
    ) -> Report<'a> {
        Report {
            input,
            output,
            passed: cage.verification.passed(),
            failures: cage.verification.failures(),
            params,
            metrics: &cage.metrics,
            verification: &cage.verification,
            timings: &cage.timings,
            info: &cage.info,
        }
    }
}

/// The report of `obbcage check`: the keys of [`Report`] that describe a cage, so that one
/// script reads both (`output` is the cage checked).
#[derive(Debug, Serialize)]
pub struct CheckReport<'a> {
    /// The model's file, or `None` for a model in memory.
    pub input: Option<&'a str>,
    /// The cage's file, or `None` for a cage in memory.
    pub output: Option<&'a str>,
    /// Always `"check"`.
    pub method: &'static str,
    /// Whether the cage passed every check.
    pub passed: bool,
    /// One phrase per failed check.
    pub failures: Vec<String>,
    /// The parameters of the checks.
    pub params: CheckParams<'a>,
    /// The figures of the cage.
    pub metrics: &'a Metrics,
    /// The exact checks and what they found.
    pub verification: &'a Verification,
    /// The check's wall-clock times.
    pub timings: CheckTimings,
    /// The facts of the check.
    pub info: CheckInfo,
}

/// The parameters of a check: those of the verification stage, under the key `generate` uses.
#[derive(Debug, Serialize)]
pub struct CheckParams<'a> {
    /// What the verification requires.
    pub verify: &'a VerifyParams,
}

/// The wall-clock times of a check, in seconds.
#[derive(Debug, Serialize)]
pub struct CheckTimings {
    /// The exact checks and the figures.
    pub verify: f64,
    /// Everything, reading the files included.
    pub total: f64,
}

/// The facts of a check.
#[derive(Debug, Serialize)]
pub struct CheckInfo {
    /// Diagonal of the model's initial box, the length the scaled figures are of.
    pub initial_box_diagonal: f64,
}

impl<'a> CheckReport<'a> {
    /// The report of `checked`, judged with `params`; the model from `input`, the cage from
    /// `output`.
    pub fn new(
        checked: &'a CheckedCage,
        params: &'a VerifyParams,
        input: Option<&'a str>,
        output: Option<&'a str>,
        verify_seconds: f64,
        total_seconds: f64,
    ) -> CheckReport<'a> {
        let v = &checked.verification;
        CheckReport {
            input,
            output,
            method: "check",
            passed: v.passed(),
            failures: v.failures(),
            params: CheckParams { verify: params },
            metrics: &checked.metrics,
            verification: v,
            timings: CheckTimings {
                verify: verify_seconds,
                total: total_seconds,
            },
            info: CheckInfo {
                initial_box_diagonal: checked.initial_box_diagonal,
            },
        }
    }
}

#[derive(Serialize)]
struct BoxEntry<'a> {
    /// Tree node id of the leaf.
    id: usize,
    parent: Option<usize>,
    depth: usize,
    #[serde(flatten)]
    obb: &'a Obb,
}

#[derive(Serialize)]
struct NodeEntry<'a> {
    id: usize,
    parent: Option<usize>,
    depth: usize,
    children: &'a [usize],
    voxels: usize,
    vertices: usize,
    t1: f64,
    t2: f64,
    outcome: &'a Outcome,
    /// The tight box, before enlargement.
    #[serde(flatten)]
    obb: &'a Obb,
}

#[derive(Serialize)]
struct SolidEntry {
    /// Tree node ids of the leaves the solid was made from (two for a merged pair, 2.4; none
    /// for a filler).
    leaves: Vec<usize>,
    /// For a filler, the tree node ids of the leaves of the ring whose tunnel it fills; absent
    /// for every other solid.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    fills: Vec<usize>,
    /// Surface points; for a box, its 8 corners (corner `i` at the high side of axis `k` where
    /// bit `k` of `i` is set).
    points: Vec<[f64; 3]>,
    /// Outward triangles indexing `points`.
    triangles: Vec<[u32; 3]>,
}

#[derive(Serialize)]
struct ObbFile<'a> {
    /// The leaf boxes of the tree (enlarged), one per leaf.
    boxes: Vec<BoxEntry<'a>>,
    /// The solids that went into the union: the boxes after registration and merging.
    solids: Vec<SolidEntry>,
    /// Every node of the tree with its tight box and how it was split.
    nodes: Vec<NodeEntry<'a>>,
    /// For each cage vertex the solids (indices into `solids`) it lies on, and for each cage
    /// triangle the solid whose face carries it.
    cage: &'a crate::stages::provenance::Provenance,
}

/// The boxes and the tree as pretty JSON (`generate --obbs FILE.json`): the leaf boxes, the
/// solids of the union, every node of the tree, and which solid made each cage vertex and
/// triangle.
pub fn obbs_json(cage: &Cage) -> String {
    let node = |id: usize| -> &TreeNode { &cage.tree.nodes[id] };
    let boxes = cage
        .tree
        .leaves
        .iter()
        .zip(&cage.tree.boxes)
        .map(|(&id, obb)| BoxEntry {
            id,
            parent: node(id).parent,
            depth: node(id).depth,
            obb,
        })
        .collect();
    let solids = cage
        .solids
        .iter()
        .map(|s| SolidEntry {
            leaves: s.leaves.clone(),
            fills: s.fills.clone(),
            points: s.shape.points().iter().map(|p| p.to_array()).collect(),
            triangles: s.shape.triangles(),
        })
        .collect();
    let nodes = cage
        .tree
        .nodes
        .iter()
        .map(|n| NodeEntry {
            id: n.id,
            parent: n.parent,
            depth: n.depth,
            children: &n.children,
            voxels: n.voxels,
            vertices: n.vertices,
            t1: n.t1,
            t2: n.t2,
            outcome: &n.outcome,
            obb: &n.obb,
        })
        .collect();
    serde_json::to_string_pretty(&ObbFile {
        boxes,
        solids,
        nodes,
        cage: &cage.provenance,
    })
    .expect("plain data serializes")
}

/// The solids as one mesh (8 vertices and 12 triangles each), to look at in any viewer.
pub fn solids_mesh(solids: &[Solid]) -> Mesh {
    let mut positions = Vec::with_capacity(8 * solids.len());
    let mut triangles = Vec::with_capacity(12 * solids.len());
    for s in solids {
        let base = positions.len() as u32;
        positions.extend(s.shape.points().iter().map(|c| c.to_array()));
        triangles.extend(s.shape.triangles().iter().map(|t| t.map(|i| base + i)));
    }
    Mesh::new(positions, triangles).expect("finite solids make a valid mesh")
}

/// The report of a voxel cage (`--method voxel`, the paper's Fig. 13 baseline). The keys that
/// scripts read (`passed`, `failures`, `metrics`, `verification`) are those of [`Report`].
#[derive(Debug, Serialize)]
pub struct VoxelReport<'a> {
    /// The model's file.
    pub input: &'a str,
    /// The cage's file, or `None` when none was written.
    pub output: Option<&'a str>,
    /// Always `"voxel"`.
    pub method: &'static str,
    /// Whether the cage passed every check.
    pub passed: bool,
    /// One phrase per failed check.
    pub failures: Vec<String>,
    /// The voxelization's parameters.
    pub voxel: &'a crate::VoxelParams,
    /// Edge of a voxel, in model units.
    pub voxel_size: f64,
    /// Voxels of the solid.
    pub solid_voxels: usize,
    /// Runs of voxels the union was made of.
    pub runs: usize,
    /// The figures of the cage.
    pub metrics: &'a Metrics,
    /// The exact checks and what they found.
    pub verification: &'a Verification,
    /// Wall-clock time of the whole cage, in seconds.
    pub seconds: f64,
}

/// One level of a hierarchical run (`--levels`): its thresholds, and its report when a cage was
/// made (verified or not), or the error that stopped it.
#[derive(Debug, Serialize)]
pub struct LevelEntry<'a> {
    /// The level's index, from 0.
    pub level: usize,
    /// Its termination threshold eta (3.1).
    pub eta: f64,
    /// Its termination threshold varsigma (3.1).
    pub varsigma: f64,
    /// Why it has no verified cage, if it has none.
    pub error: Option<String>,
    /// Its report, when a cage was made (verified or not), flattened into the entry.
    #[serde(flatten)]
    pub report: Option<Report<'a>>,
}

/// The report of a hierarchical run (`--levels`, paper 3.5): one voxelization, one entry per
/// level. Each level's `timings.voxelize` is the shared `voxelize_seconds`;
/// `total_seconds` counts it once.
#[derive(Debug, Serialize)]
pub struct LevelsReport<'a> {
    /// The model's file, or `None` for a model in memory.
    pub input: Option<&'a str>,
    /// The one voxelization's wall-clock time, in seconds.
    pub voxelize_seconds: f64,
    /// Everything, the voxelization once.
    pub total_seconds: f64,
    /// One entry per level.
    pub levels: Vec<LevelEntry<'a>>,
}
