//! What a run hands out: the [`Cage`] with its figures, the facts of the run ([`RunInfo`]) and
//! each stage's time ([`Timings`]). Reports add with `+=` where clusters' cages are joined.

use crate::error::Error;
use crate::mesh::Mesh;
use crate::stages::handles::HandleReport;
use crate::stages::improve::ImproveReport;
use crate::stages::merge::{MergeReport, Solid};
use crate::stages::metrics::Metrics;
use crate::stages::provenance::Provenance;
use crate::stages::tree::{self, ObbTree, Refinement};
use crate::stages::verify::Verification;
use crate::stages::voxel::parts::Parts;
use crate::stages::voxel::Holes;
use serde::Serialize;
use std::ops::AddAssign;

/// Wall-clock time of each stage, in seconds.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timings {
    /// The voxelization this cage was made from. Cages made from one
    /// [`Voxelized`](super::Voxelized) (the levels of [`generate_levels`](super::generate_levels))
    /// all report the same shared time, and each `total` includes it: count it once when
    /// summing over levels.
    pub voxelize: f64,
    /// Building the OBB tree.
    pub tree: f64,
    /// Refining chosen leaves of the tree (3.4, Fig. 18); 0 without a refinement.
    pub refine: f64,
    /// Registration and merging.
    pub merge: f64,
    /// Finding and filling the union's spurious handles.
    pub handles: f64,
    /// The exact union, over every repair attempt.
    pub union: f64,
    /// The mesh improvement, over every repair attempt.
    pub improve: f64,
    /// The exact checks, and the measuring of the cage that is handed out.
    pub verify: f64,
    /// Everything, the voxelization included.
    pub total: f64,
}

/// Facts about the run that a user may want to know. With several clusters of parts (see
/// `parts`), the counts are summed over the clusters, the grid is the finest cluster's, and
/// `parts` has each cluster's own figures.
#[derive(Debug, Clone, Serialize)]
pub struct RunInfo {
    /// Edge of a voxel, in model units.
    pub voxel_size: f64,
    /// The edge asked for, when its grid was over the cell cap and was coarsened to
    /// `voxel_size` (the paper profile); `None` otherwise.
    pub voxel_size_coarsened_from: Option<f64>,
    /// Cells of the grid along each axis of the initial frame.
    pub grid: [usize; 3],
    /// Voxels the surface touches.
    pub feature_voxels: usize,
    /// Voxels inside the surface.
    pub inner_voxels: usize,
    /// The model's boundary loops and whether they were filled before the flood fill (2.1,
    /// 3.7); all zero for a closed model.
    pub holes: Holes,
    /// Nodes of the OBB tree, leaves included.
    pub tree_nodes: usize,
    /// Guards that stopped splitting, with how many nodes each stopped.
    pub guards_fired: Vec<(tree::Guard, usize)>,
    /// What the local modification did (3.4, Fig. 18): the leaves refined into which, and the
    /// ones a guard refused. Absent (and not in the report) without a refinement.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refinement: Option<Refinement>,
    /// What registration and merging tried, kept and rejected.
    pub merge: MergeReport,
    /// The genus of the union of the boxes, the model's, and the fillers added.
    pub handles: HandleReport,
    /// What the mesh improvement did, when it ran.
    pub improve: Option<ImproveReport>,
    /// Connected solid parts of the union.
    pub solid_parts: usize,
    /// Inner voids of the union whose walls were dropped.
    pub voids_dropped: usize,
    /// Union redone after a failed verification: first without the merges, then with every
    /// solid grown a little.
    pub repairs: usize,
    /// Merged pairs in the cage as written: `merge.kept`, or 0 when a repair undid them.
    pub merged_solids: usize,
    /// Diagonal of the initial box, in model units: the scale of the scaled distances and of
    /// every parameter given as a fraction of the diagonal. With several clusters, the whole
    /// model's initial box, the scale of the scaled distances; each cluster's parameters are
    /// fractions of its own diagonal (`parts`).
    pub initial_box_diagonal: f64,
    /// The model's connected parts and the clusters they were voxelized in, each with how it
    /// was handled ([`VoxelParams::parts`](crate::stages::voxel::VoxelParams::parts)). Absent
    /// (and not in the report) for a model of one part.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub parts: Option<PartsInfo>,
    /// The vertex budget asked for and whether the cage met it ([`Budget`]). Absent (and not
    /// in the report) without `--max-vertices`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub budget: Option<Budget>,
}

/// A vertex budget ([`ImproveParams::max_vertices`](crate::stages::improve::ImproveParams))
/// and how the cage came out against it (ours). The improvement collapses edges down to the
/// budget only while each collapse keeps the cage verified, so a budget below what the model's
/// parts need is missed, and said so here rather than silently.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Budget {
    /// The budget asked for, in cage vertices.
    pub max_vertices: u32,
    /// `None` when the cage has at most `max_vertices` vertices; else what was asked and what
    /// the cage has.
    pub missed: Option<BudgetMissed>,
}

/// A missed vertex budget: the vertices asked for and the cage's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct BudgetMissed {
    /// `--max-vertices`.
    pub requested: u32,
    /// The cage's vertices.
    pub got: usize,
}

impl Budget {
    /// The budget of `params` against a cage of `vertices` vertices; `None` without one.
    pub fn of(max_vertices: Option<u32>, vertices: usize) -> Option<Budget> {
        max_vertices.map(|max| Budget {
            max_vertices: max,
            missed: (vertices > max as usize).then_some(BudgetMissed {
                requested: max,
                got: vertices,
            }),
        })
    }
}

/// How a model of several connected parts was voxelized and caged (ours; see
/// [`crate::stages::voxel::parts`]).
#[derive(Debug, Clone, Serialize)]
pub struct PartsInfo {
    /// Connected parts of the model (components of its triangles).
    pub parts: usize,
    /// The rule that clustered them.
    pub rule: Parts,
    /// The clusters, each with a grid and a cage of its own, in the order their cages are in
    /// the joined cage (by smallest model vertex); one for a model on one grid.
    pub clusters: Vec<ClusterInfo>,
}

/// One cluster of parts, its grid and its cage (ours).
#[derive(Debug, Clone, Serialize)]
pub struct ClusterInfo {
    /// Parts in the cluster.
    pub parts: usize,
    /// The model's vertices and triangles in the cluster.
    pub model_vertices: usize,
    /// See `model_vertices`.
    pub model_triangles: usize,
    /// Edge of a voxel of the cluster's grid, in model units.
    pub voxel_size: f64,
    /// Cells of the cluster's grid along each axis.
    pub grid: [usize; 3],
    /// Diagonal of the cluster's initial box, in model units: what the cluster's parameters
    /// given as a fraction of the diagonal are fractions of.
    pub initial_box_diagonal: f64,
    /// Tree ids of the cluster's nodes before any refinement: `first_node` and the
    /// `tree_nodes_before_refinement - 1` ids after it (nodes a refinement adds come after
    /// every cluster's, in cluster order).
    pub first_node: usize,
    /// See `first_node`.
    pub tree_nodes_before_refinement: usize,
    /// Leaf boxes of the cluster's tree, as handed to the merge.
    pub obbs: usize,
    /// The cluster's cage vertices are those from `first_cage_vertex` on, `cage_vertices` of
    /// them, in the joined cage; its triangles likewise.
    pub first_cage_vertex: usize,
    /// See `first_cage_vertex`.
    pub cage_vertices: usize,
    /// See `first_cage_vertex`.
    pub first_cage_triangle: usize,
    /// See `first_cage_vertex`.
    pub cage_triangles: usize,
    /// The cluster's share of `--max-vertices` and `--min-vertices`, when asked for.
    pub max_vertices: Option<u32>,
    /// See `max_vertices`.
    pub min_vertices: Option<u32>,
    /// Volume of the cluster's cage over that of its parts.
    pub volume_ratio: Option<f64>,
    /// How the cluster came to be: empty for a cluster as the gap rule found it; else one
    /// phrase per merge of clusters that had to be run as one (a voxelization or a cage that
    /// failed, cages whose boxes met), in order.
    pub merged: Vec<String>,
}

/// A generated cage with its boxes and figures.
#[derive(Debug, Clone)]
pub struct Cage {
    /// The cage: closed, oriented outward, verified unless handed out in [`Error::Unverified`].
    /// With several clusters of parts, every cluster's cage in turn ([`RunInfo::parts`] says
    /// where each begins).
    pub mesh: Mesh,
    /// The OBB tree, every node with its box and how it was split. With several clusters of
    /// parts, a forest: every cluster's tree in turn (one root each), then the nodes a
    /// refinement added; its `leaf_cells` are then empty (each cluster has a grid of its own)
    /// and its `leaf_vertices` index the whole model.
    pub tree: ObbTree,
    /// The solids that went into the union: the tree's enlarged leaves, registered and merged
    /// where that was safe, grown by any repair.
    pub solids: Vec<Solid>,
    /// The outcome of every exact check.
    pub verification: Verification,
    /// Which solids each cage vertex lies on and which solid's face carries each triangle.
    pub provenance: Provenance,
    /// The paper's Table 1 figures and ours.
    pub metrics: Metrics,
    /// Time per stage.
    pub timings: Timings,
    /// Facts about the run.
    pub info: RunInfo,
}

impl Cage {
    /// The cage if it passed its verification; else [`Error::Unverified`] holding it, with the
    /// repairs that were tried (`info.repairs`) and the checks that failed.
    pub(crate) fn checked(self) -> Result<Cage, Error> {
        if self.verification.passed() {
            return Ok(self);
        }
        Err(Error::Unverified {
            attempts: self.info.repairs,
            failures: self.verification.failures(),
            cage: Box::new(self),
        })
    }
}

impl AddAssign<&Timings> for Timings {
    /// Adds each stage's time of `other` (another cluster's cage) to this one's.
    fn add_assign(&mut self, other: &Timings) {
        self.voxelize += other.voxelize;
        self.tree += other.tree;
        self.refine += other.refine;
        self.merge += other.merge;
        self.handles += other.handles;
        self.union += other.union;
        self.improve += other.improve;
        self.verify += other.verify;
        self.total += other.total;
    }
}

impl AddAssign<&RunInfo> for RunInfo {
    /// Adds the facts of `other`, another cluster's run: the counts and the reports summed, the
    /// finer grid kept (this one's of two equal). What needs the joined tree or the whole
    /// model (`refinement`, `initial_box_diagonal`, `parts`, `budget`) is left for the join to
    /// set.
    fn add_assign(&mut self, other: &RunInfo) {
        if other.voxel_size < self.voxel_size {
            self.voxel_size = other.voxel_size;
            self.voxel_size_coarsened_from = other.voxel_size_coarsened_from;
            self.grid = other.grid;
        }
        self.feature_voxels += other.feature_voxels;
        self.inner_voxels += other.inner_voxels;
        self.holes += &other.holes;
        self.tree_nodes += other.tree_nodes;
        for &(guard, n) in &other.guards_fired {
            match self.guards_fired.iter_mut().find(|(g, _)| *g == guard) {
                Some((_, m)) => *m += n,
                None => self.guards_fired.push((guard, n)),
            }
        }
        self.merge += &other.merge;
        self.handles += &other.handles;
        // The improvement's figures only when every cluster's improvement ran.
        self.improve = match (self.improve.take(), &other.improve) {
            (Some(mut a), Some(b)) => {
                a += b;
                Some(a)
            }
            _ => None,
        };
        self.solid_parts += other.solid_parts;
        self.voids_dropped += other.voids_dropped;
        self.repairs += other.repairs;
        self.merged_solids += other.merged_solids;
    }
}
