//! Machine-readable outputs: the JSON report and the boxes (JSON and OBJ).

use crate::mesh::Mesh;
use crate::metrics::Metrics;
use crate::obb::Obb;
use crate::tree::{Outcome, TreeNode};
use crate::verify::Verification;
use crate::{Cage, CageParams, RunInfo, Timings};
use serde::Serialize;

/// The run report (`--report FILE.json`, `--json`).
#[derive(Debug, Serialize)]
pub struct Report<'a> {
    pub input: &'a str,
    pub output: Option<&'a str>,
    pub passed: bool,
    pub failures: Vec<String>,
    pub params: ParamsReport,
    pub metrics: &'a Metrics,
    pub verification: &'a Verification,
    pub timings: &'a Timings,
    pub info: &'a RunInfo,
}

/// The parameters in force, flat, named as the CLI flags.
#[derive(Debug, Serialize)]
pub struct ParamsReport {
    pub voxel_size_rule: String,
    pub max_cells: u64,
    pub split_rule: crate::tree::SplitRule,
    pub eta: f64,
    pub varsigma: f64,
    pub enlarge: f64,
    pub min_jump: f64,
    pub equal_variance: f64,
    pub min_voxels: usize,
    pub min_share: f64,
    pub max_depth: usize,
    pub max_leaves: usize,
    pub repair_attempts: usize,
    pub repair_growth: f64,
}

impl ParamsReport {
    pub fn new(p: &CageParams) -> ParamsReport {
        ParamsReport {
            voxel_size_rule: format!("{:?}", p.voxel.size),
            max_cells: p.voxel.max_cells,
            split_rule: p.tree.split_rule,
            eta: p.tree.eta,
            varsigma: p.tree.varsigma,
            enlarge: p.tree.enlarge,
            min_jump: p.tree.min_jump,
            equal_variance: p.tree.equal_variance,
            min_voxels: p.tree.min_voxels,
            min_share: p.tree.min_share,
            max_depth: p.tree.max_depth,
            max_leaves: p.tree.max_leaves,
            repair_attempts: p.repair.attempts,
            repair_growth: p.repair.growth,
        }
    }
}

impl<'a> Report<'a> {
    pub fn new(
        cage: &'a Cage,
        params: &CageParams,
        input: &'a str,
        output: Option<&'a str>,
    ) -> Report<'a> {
        Report {
            input,
            output,
            passed: cage.verification.passed(),
            failures: cage.verification.failures(),
            params: ParamsReport::new(params),
            metrics: &cage.metrics,
            verification: &cage.verification,
            timings: &cage.timings,
            info: &cage.info,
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
struct ObbFile<'a> {
    /// The boxes that went into the union (enlarged), one per leaf.
    boxes: Vec<BoxEntry<'a>>,
    /// Every node of the tree with its tight box and how it was split.
    nodes: Vec<NodeEntry<'a>>,
}

/// The boxes and the tree as pretty JSON.
pub fn obbs_json(cage: &Cage) -> String {
    let node = |id: usize| -> &TreeNode { &cage.tree.nodes[id] };
    let boxes = cage
        .tree
        .leaves
        .iter()
        .zip(&cage.boxes)
        .map(|(&id, obb)| BoxEntry {
            id,
            parent: node(id).parent,
            depth: node(id).depth,
            obb,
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
    serde_json::to_string_pretty(&ObbFile { boxes, nodes }).expect("plain data serializes")
}

/// The boxes as one mesh (8 vertices and 12 triangles each), to look at in any viewer.
pub fn obbs_mesh(boxes: &[Obb]) -> Mesh {
    const QUADS: [[u32; 4]; 6] = [
        [0, 4, 6, 2],
        [1, 3, 7, 5],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 2, 3, 1],
        [4, 5, 7, 6],
    ];
    let mut positions = Vec::with_capacity(8 * boxes.len());
    let mut triangles = Vec::with_capacity(12 * boxes.len());
    for b in boxes {
        let base = positions.len() as u32;
        positions.extend(b.corners().iter().map(|c| c.to_array()));
        for q in QUADS {
            triangles.push([base + q[0], base + q[1], base + q[2]]);
            triangles.push([base + q[0], base + q[2], base + q[3]]);
        }
    }
    Mesh::new(positions, triangles).expect("finite boxes make a valid mesh")
}
