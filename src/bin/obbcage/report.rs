//! Machine-readable outputs: the JSON report and the boxes (JSON and OBJ).

use obbcage::check::CheckedCage;
use obbcage::obb::Obb;
use obbcage::stages::merge::Solid;
use obbcage::stages::metrics::Metrics;
use obbcage::stages::tree::{Outcome, TreeNode};
use obbcage::{Cage, CageParams, Mesh, RunInfo, Timings, Verification, VerifyParams};
use serde::Serialize;

/// The run report (`--report FILE.json`, `--json`).
#[derive(Debug, Serialize)]
pub struct Report<'a> {
    pub input: &'a str,
    pub output: Option<&'a str>,
    pub passed: bool,
    pub failures: Vec<String>,
    /// Every parameter in force, as the library holds them: one object per stage.
    pub params: &'a CageParams,
    pub metrics: &'a Metrics,
    pub verification: &'a Verification,
    pub timings: &'a Timings,
    pub info: &'a RunInfo,
}

impl<'a> Report<'a> {
    pub fn new(
        cage: &'a Cage,
        params: &'a CageParams,
        input: &'a str,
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
    pub input: &'a str,
    pub output: &'a str,
    pub method: &'static str,
    pub passed: bool,
    pub failures: Vec<String>,
    pub params: CheckParams<'a>,
    pub metrics: &'a Metrics,
    pub verification: &'a Verification,
    pub timings: CheckTimings,
    pub info: CheckInfo,
}

/// The parameters of a check: those of the verification stage, under the key `generate` uses.
#[derive(Debug, Serialize)]
pub struct CheckParams<'a> {
    pub verify: &'a VerifyParams,
}

#[derive(Debug, Serialize)]
pub struct CheckTimings {
    pub verify: f64,
    pub total: f64,
}

#[derive(Debug, Serialize)]
pub struct CheckInfo {
    pub initial_box_diagonal: f64,
}

impl<'a> CheckReport<'a> {
    pub fn new(
        checked: &'a CheckedCage,
        params: &'a VerifyParams,
        input: &'a str,
        output: &'a str,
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
    cage: &'a obbcage::stages::provenance::Provenance,
}

/// The boxes and the tree as pretty JSON.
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
    pub input: &'a str,
    pub output: Option<&'a str>,
    pub method: &'static str,
    pub passed: bool,
    pub failures: Vec<String>,
    pub voxel: &'a obbcage::VoxelParams,
    pub voxel_size: f64,
    pub solid_voxels: usize,
    pub runs: usize,
    pub metrics: &'a Metrics,
    pub verification: &'a Verification,
    pub seconds: f64,
}

/// One level of a hierarchical run (`--levels`): its thresholds, and its report when a cage was
/// made (verified or not), or the error that stopped it.
#[derive(Debug, Serialize)]
pub struct LevelEntry<'a> {
    pub level: usize,
    pub eta: f64,
    pub varsigma: f64,
    pub error: Option<String>,
    #[serde(flatten)]
    pub report: Option<Report<'a>>,
}

/// The report of a hierarchical run (`--levels`, paper 3.5): one voxelization, one entry per
/// level. Each level's `timings.voxelize` is the shared `voxelize_seconds`;
/// `total_seconds` counts it once.
#[derive(Debug, Serialize)]
pub struct LevelsReport<'a> {
    pub input: &'a str,
    pub voxelize_seconds: f64,
    pub total_seconds: f64,
    pub levels: Vec<LevelEntry<'a>>,
}
