//! The pipeline of Alg. 1, stage by stage: [`generate_cage`] (one cage), [`Voxelized`] (a model
//! voxelized once, for several cages) and [`generate_levels`] (hierarchical cages, 3.5).
//!
//! [`Voxelized::cage`] is the recipe: one stage call per line, each timed. The stages are in
//! [`crate::stages`]; this file only orders them, keeps their reports and repairs a cage that
//! fails verification.

use crate::error::Error;
use crate::mesh::Mesh;
use crate::stages::handles::{self, Filler, HandleParams, HandleReport};
use crate::stages::improve::{self, ImproveParams, ImproveReport};
use crate::stages::merge::{self, MergeParams, MergeReport, Solid};
use crate::stages::metrics::{self, Metrics};
use crate::stages::provenance::{self, Provenance};
use crate::stages::tree::{self, ObbTree, RefineParams, Refinement, TreeParams};
use crate::stages::union::{self, Shell};
use crate::stages::verify::{self, Verification, VerifyParams};
use crate::stages::voxel::parts::{self, Cluster, Parts};
use crate::stages::voxel::{self, Holes, VoxelParams, Voxels};
use glam::DVec3;
use serde::Serialize;
use std::sync::Arc;
use std::time::Instant;

mod clusters;

/// Which pipeline a set of parameters starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Profile {
    /// This project's best pipeline: the paper's stages and thresholds plus our additions
    /// ([`CageParams::ours`], the default).
    #[default]
    Ours,
    /// The paper's method ([`CageParams::paper`]): its voxel size and readings, none of our
    /// additions but the guards and our reading of T1.
    Paper,
}

/// Parameters of the cage generator, one struct per stage. `Default` is [`CageParams::ours`],
/// this project's best pipeline: the paper's stages and thresholds, plus the additions each
/// field marks as ours. [`CageParams::paper`] is the paper's method.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct CageParams {
    /// The profile these parameters started from; single fields may have been changed since.
    pub profile: Profile,
    /// Voxelization (2.1).
    pub voxel: VoxelParams,
    /// The OBB tree: slicing rule, termination and guards (2.2, 2.3, 3.1).
    pub tree: TreeParams,
    /// Registration and merging (2.4, Alg. 2).
    pub merge: MergeParams,
    /// Filling the tunnels the union of boxes has beyond the model's genus (ours).
    pub handles: HandleParams,
    /// Mesh improvement (2.5) and our additions to it.
    pub improve: ImproveParams,
    /// What to do when a cage fails verification (ours).
    pub repair: RepairParams,
    /// What the verification requires beyond the fixed checks (ours).
    pub verify: VerifyParams,
    /// Leaves of the tree to slice further, local modification (3.4, Fig. 18). Default none.
    pub refine: RefineParams,
}

/// What to do when a cage fails verification (ours: the paper has no verification step).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RepairParams {
    /// How many times to redo the union after a failed verification, first without the
    /// merges, then with every solid grown by `growth`, before giving up. Default 3.
    pub attempts: usize,
    /// Relative growth of every solid per attempt (a factor of its enlarged size, no unit).
    /// Default 0.01.
    pub growth: f64,
}

impl Default for RepairParams {
    fn default() -> Self {
        RepairParams {
            attempts: 3,
            growth: 0.01,
        }
    }
}

/// Wall-clock time of each stage, in seconds.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timings {
    /// The voxelization this cage was made from. Cages made from one [`Voxelized`] (the levels
    /// of [`generate_levels`]) all report the same shared time, and each `total` includes it:
    /// count it once when summing over levels.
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
    /// was handled ([`VoxelParams::parts`]). Absent (and not in the report) for a model of
    /// one part.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub parts: Option<PartsInfo>,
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

impl CageParams {
    /// This project's best pipeline (the default): every stage's `Default`.
    pub fn ours() -> CageParams {
        CageParams::default()
    }

    /// The paper's method: the voxel size of 2.1 (the minimum distance between two mesh
    /// vertices; the finest grid under the cell cap where that one is over it), the paper's
    /// thresholds everywhere, and none of this project's additions (no
    /// fill rule, no short-edge collapses, no tightening, no rebalancing). The guards against
    /// endless splitting, the verification and the repair stay, as in every profile.
    ///
    /// Every stage reads the paper's text as literally as it allows, each reading written down
    /// beside its field: the tree ([`TreeParams::paper`]: f counts the whole cross-section, a
    /// least-squares B-spline fit of f, the jump against the nearest maximum), the merge test
    /// ([`MergeParams::paper`]: a merged solid that meets the model or another box is
    /// discarded) and the improvement ([`ImproveParams::paper`]: caps split at the midpoint of
    /// the opposite edge and the halves taken as needles, needles merged where the exact guard
    /// finds no contact with the model, swept until none collapses, then one sweep of flips).
    /// Two things of ours remain: T1 is read over f's interior
    /// minima, as in ours, because min f over every sample never lets a box end (the readings
    /// the text allows were measured, README "The paper profile"), and the guards against
    /// endless splitting, `min_share` above all, also decide where a box may be cut; the box
    /// count depends on them.
    pub fn paper() -> CageParams {
        CageParams {
            profile: Profile::Paper,
            voxel: VoxelParams::paper(),
            tree: TreeParams::paper(),
            merge: MergeParams::paper(),
            handles: HandleParams::paper(),
            improve: ImproveParams::paper(),
            repair: RepairParams::default(),
            verify: VerifyParams::default(),
            refine: RefineParams::default(),
        }
    }

    /// Checks every stage's parameters, before any work is done.
    pub fn validate(&self) -> Result<(), Error> {
        self.tree.validate()?;
        self.refine.validate()?;
        self.improve.validate()?;
        self.merge.validate()?;
        self.handles.validate()?;
        self.verify.validate()?;
        Ok(())
    }

    /// These parameters with the termination thresholds of one level of a hierarchy (3.5).
    pub fn with_level(&self, (eta, varsigma): (f64, f64)) -> CageParams {
        let mut params = self.clone();
        params.tree.eta = eta;
        params.tree.varsigma = varsigma;
        params
    }
}

/// A model voxelized once, with its point set P (2.1), ready to give any number of cages
/// (hierarchical cages, 3.5, Fig. 12): each [`Voxelized::cage`] builds its own tree, merges,
/// unites, improves and verifies, and none voxelizes again. [`generate_cage`] is the one-call
/// shortcut.
///
/// A model whose parts lie far apart ([`VoxelParams::parts`]) is voxelized on one grid per
/// cluster of parts; each cage then runs the pipeline on every cluster and joins the cages
/// (see [`Voxelized::cage`]).
#[derive(Debug, Clone)]
pub struct Voxelized<'m> {
    model: &'m Mesh,
    params: VoxelParams,
    grids: Grids,
    /// Connected parts of the model.
    parts: usize,
    /// Why the clusters of parts were merged into the one grid, when they were.
    merged: Vec<String>,
    seconds: f64,
}

/// The grid of the whole model, or one per cluster of its parts.
#[derive(Debug, Clone)]
#[allow(
    clippy::large_enum_variant,
    reason = "one per voxelization, moved rarely: a box would only add an indirection"
)]
enum Grids {
    One(Grid),
    Clusters(Vec<Arc<ClusterGrid>>, clusters::ClusterVoxels),
}

/// One voxel grid with the rest of the point set P: what the stages after the voxelization
/// need, with the model (or the cluster of its parts) it was made from kept apart.
#[derive(Debug, Clone)]
pub(crate) struct Grid {
    voxels: Voxels,
    /// The mesh vertices, the part of P the tree takes apart from the inner voxels.
    vertices: Vec<DVec3>,
    /// The model's genus ([`Mesh::genus`]; `None` for a point cloud, whose cage may have no
    /// handle).
    model_genus: Option<usize>,
    seconds: f64,
}

/// A cluster of the model's parts with a grid of its own.
#[derive(Debug, Clone)]
pub(crate) struct ClusterGrid {
    /// Which parts, vertices and triangles of the model.
    pub(crate) cluster: Cluster,
    /// The cluster as a mesh of its own ([`Cluster::mesh`]).
    pub(crate) mesh: Mesh,
    pub(crate) grid: Grid,
    /// Why clusters were merged into this one, in order; empty for a cluster as found.
    pub(crate) merged: Vec<String>,
}

impl<'m> Voxelized<'m> {
    /// Voxelizes `model` in its initial frame and forms the point set P (2.1): on one grid,
    /// or on one grid per cluster of its parts ([`VoxelParams::parts`]). A cluster that
    /// cannot be voxelized on its own (a flat part, say) is merged with the nearest cluster.
    pub fn new(model: &'m Mesh, params: &VoxelParams) -> Result<Voxelized<'m>, Error> {
        let t = Instant::now();
        params.parts.validate()?;
        let clusters = match params.parts {
            Parts::Clusters { gap, .. } if !model.is_point_cloud() => parts::clusters(model, gap),
            _ => Vec::new(),
        };
        let parts = match clusters.len() {
            _ if model.is_point_cloud() => 1,
            0 => parts::parts(model).len().max(1),
            _ => clusters.iter().map(|c| c.parts.len()).sum::<usize>().max(1),
        };
        let mut merged = Vec::new();
        let grids = if clusters.len() > 1 {
            let todo: Vec<(Cluster, Vec<String>)> =
                clusters.into_iter().map(|c| (c, Vec::new())).collect();
            let voxels = clusters::ClusterVoxels::new(model, &todo, params);
            let mut grids = clusters::voxelize(model, Vec::new(), todo, &voxels)?;
            if grids.len() == 1 {
                // Every cluster was merged into one: the whole model, on one grid.
                let one = Arc::unwrap_or_clone(grids.pop().expect("one grid"));
                merged = one.merged;
                Grids::One(one.grid)
            } else {
                Grids::Clusters(grids, voxels)
            }
        } else {
            Grids::One(Grid::new(model, params)?)
        };
        Ok(Voxelized {
            model,
            params: params.clone(),
            grids,
            parts,
            merged,
            seconds: t.elapsed().as_secs_f64(),
        })
    }

    /// The voxel grid: the only one, or the first cluster's when there are several (see
    /// [`Voxelized::grids`]).
    pub fn voxels(&self) -> &Voxels {
        self.grids()[0]
    }

    /// Every voxel grid: one, or one per cluster of parts in the order of their cages.
    pub fn grids(&self) -> Vec<&Voxels> {
        match &self.grids {
            Grids::One(g) => vec![&g.voxels],
            Grids::Clusters(c, _) => c.iter().map(|c| &c.grid.voxels).collect(),
        }
    }

    /// Wall-clock time of the voxelization, in seconds: the `voxelize` time of every cage made
    /// from it.
    pub fn seconds(&self) -> f64 {
        self.seconds
    }

    /// Generates a verified cage from this voxelization (Alg. 1 from 2.2 on), with the leaves
    /// `params.refine` chooses sliced further (3.4, Fig. 18) when it chooses any. `params.voxel`
    /// must be the voxel parameters this was made with ([`Error::VoxelParamsMismatch`]
    /// otherwise). A cage that fails verification is returned only inside
    /// [`Error::Unverified`].
    ///
    /// With several clusters of parts, every cluster's tree is built, then refined, merged,
    /// united, improved and verified on its own, and the cages are joined into one, verified
    /// again as one against the whole model. The tree ids are those of the joined tree (every
    /// cluster's nodes in turn, then the nodes a refinement added), so `params.refine` names
    /// leaves as the `--obbs` output of the same run without refinement does; a vertex budget
    /// is shared among the clusters in proportion to their leaf boxes (at least 4 each).
    /// Clusters whose cages' bounding boxes meet, and a cluster whose run fails, are merged
    /// (with each other, or with the nearest cluster) and run again as one, down to one grid
    /// for the whole model; the report says so ([`RunInfo::parts`]).
    pub fn cage(&self, params: &CageParams) -> Result<Cage, Error> {
        let start = Instant::now();
        self.check(params)?;
        let grids = match &self.grids {
            Grids::One(grid) => {
                let cage = grid.cage(self.model, params, self.seconds, start);
                return self.one_grid_info(cage);
            }
            Grids::Clusters(grids, voxels) => (grids, voxels),
        };
        clusters::cage(
            self.model,
            grids.0.clone(),
            grids.1,
            params,
            self.parts,
            self.seconds,
            start,
        )
    }

    /// Local modification (3.4, Fig. 18): slices the leaves `params.refine` chooses of `tree`
    /// (a cage's tree from this voxelization, refined before or not) further by the slicing
    /// rule, then merges, unites, improves and verifies as [`Voxelized::cage`] does. Every
    /// other leaf keeps its box to the bit; new nodes get new ids, after the tree's. An unknown
    /// leaf id or a region without a leaf is an input error listing the leaves' ids. A model
    /// on several grids ([`VoxelParams::parts`]) has no one tree to refine: give the leaves in
    /// `params.refine` to [`Voxelized::cage`] instead ([`Error::RefineClusters`] otherwise).
    pub fn refine(&self, tree: &ObbTree, params: &CageParams) -> Result<Cage, Error> {
        let start = Instant::now();
        self.check(params)?;
        let grid = match &self.grids {
            Grids::One(grid) => grid,
            Grids::Clusters(c, _) => return Err(Error::RefineClusters { clusters: c.len() }),
        };
        let mut timings = grid.timings(self.seconds);
        let (tree, refinement) = timed(&mut timings.refine, || {
            tree::refine_tree(
                &grid.voxels,
                &grid.vertices,
                tree,
                &params.refine,
                &params.tree,
            )
        })?;
        let cage = grid.finish(
            self.model,
            tree,
            Some(refinement),
            timings,
            self.seconds,
            start,
            params,
        );
        self.one_grid_info(cage)
    }

    /// Refuses parameters this voxelization was not made with, or out of range.
    fn check(&self, params: &CageParams) -> Result<(), Error> {
        if params.voxel != self.params {
            return Err(Error::VoxelParamsMismatch);
        }
        params.validate()
    }

    /// A cage of the whole model on one grid, with the parts said in its report when the
    /// model has several.
    fn one_grid_info(&self, cage: Result<Cage, Error>) -> Result<Cage, Error> {
        let merged = self.merged.clone();
        clusters::with_parts_info(cage, self.model, self.parts, self.params.parts, merged)
    }
}

impl Grid {
    /// Voxelizes `model` (the whole model, or a cluster of its parts) in its initial frame and
    /// forms the point set P (2.1).
    pub(crate) fn new(model: &Mesh, params: &VoxelParams) -> Result<Grid, Error> {
        let t = Instant::now();
        let voxels = voxel::voxelize(model, params)?;
        let vertices = model
            .positions()
            .iter()
            .map(|&p| DVec3::from_array(p))
            .collect();
        Ok(Grid {
            voxels,
            vertices,
            model_genus: model.genus(),
            seconds: t.elapsed().as_secs_f64(),
        })
    }

    /// The cage of `model`, the mesh this grid was made from (Alg. 1 from 2.2 on):
    /// [`Voxelized::cage`] for one grid. `voxelized` is the time of the whole voxelization.
    fn cage(
        &self,
        model: &Mesh,
        params: &CageParams,
        voxelized: f64,
        start: Instant,
    ) -> Result<Cage, Error> {
        let mut timings = self.timings(voxelized);
        let t = &mut timings;

        // 2.2, 2.3: split boxes by the slicing rule until the termination condition holds.
        let tree = timed(&mut t.tree, || self.tree(params))?;
        // 3.4, Fig. 18: slice the chosen leaves further, when any are chosen.
        let (tree, refinement) = if params.refine.is_empty() {
            (tree, None)
        } else {
            let (tree, r) = timed(&mut t.refine, || self.refine(&tree, &params.refine, params))?;
            (tree, Some(r))
        };
        self.finish(model, tree, refinement, timings, voxelized, start, params)
    }

    /// The OBB tree of this grid (2.2, 2.3).
    pub(crate) fn tree(&self, params: &CageParams) -> Result<ObbTree, Error> {
        Ok(tree::build_tree(
            &self.voxels,
            &self.vertices,
            &params.tree,
        )?)
    }

    /// `tree` with the leaves `refine` chooses sliced further (3.4, Fig. 18).
    pub(crate) fn refine(
        &self,
        tree: &ObbTree,
        refine: &RefineParams,
        params: &CageParams,
    ) -> Result<(ObbTree, Refinement), Error> {
        Ok(tree::refine_tree(
            &self.voxels,
            &self.vertices,
            tree,
            refine,
            &params.tree,
        )?)
    }

    /// The timings of a cage from this grid, before its stages run; `voxelized` is the time
    /// of the voxelization it counts.
    pub(crate) fn timings(&self, voxelized: f64) -> Timings {
        Timings {
            voxelize: voxelized,
            ..Timings::default()
        }
    }

    /// The wall-clock time of this grid's voxelization, in seconds.
    pub(crate) fn seconds(&self) -> f64 {
        self.seconds
    }

    /// Alg. 1 from the tree on: merge, unite, improve, verify, repair, measure. `model` is the
    /// mesh this grid was made from; `voxelized` the voxelization time `timings.total` adds.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn finish(
        &self,
        model: &Mesh,
        tree: ObbTree,
        refinement: Option<Refinement>,
        mut timings: Timings,
        voxelized: f64,
        start: Instant,
        params: &CageParams,
    ) -> Result<Cage, Error> {
        let voxels = &self.voxels;
        let diagonal = voxels.initial_box.diagonal();
        let t = &mut timings;
        let threads = params.improve.threads;
        // The model's AABB tree, for the improvement and the verification of every attempt, and
        // its volume, for the metrics. With two threads they are made on the second while the
        // boxes are merged and united (the union's own second thread shares the cores with
        // it), and the first stage that uses the tree is timed with the wait for them; with
        // one, they are made then, in that stage.
        let first_user = if params.improve.enabled {
            &mut t.improve
        } else {
            &mut t.verify
        };
        let model_facts = || {
            (
                verify::ModelSurface::new(model),
                metrics::model_volume(model),
            )
        };
        let (mut solids, merge_report, handle_report, first_shell, (surface, model_volume)) =
            std::thread::scope(|scope| {
                // Where no thread can be had, they are made here after the union.
                let building = (threads >= 2)
                    .then(|| {
                        std::thread::Builder::new()
                            .spawn_scoped(scope, model_facts)
                            .ok()
                    })
                    .flatten();
                // 2.4, Alg. 2: register and merge adjacent boxes of similar orientation and size.
                let (mut solids, merge_report) = timed(&mut t.merge, || {
                    merge::register_and_merge(&tree, voxels, &params.merge)
                });
                // Ours: fill the tunnels the union of the boxes has beyond the model's genus.
                let (fillers, handle_report) = timed(&mut t.handles, || {
                    let allowed = self.model_genus.unwrap_or(0);
                    handles::fill_handles(&tree.boxes, allowed, voxels.size, &params.handles)
                });
                solids.extend(filler_solids(&fillers, &tree));
                // 2.4: unite the solids exactly and keep the outer shell of each solid part.
                let shell = timed(&mut t.union, || {
                    union::union_solids(&merge::shapes(&solids), threads)
                });
                let surface = timed(first_user, || match building {
                    Some(b) => b.join().unwrap_or_else(|p| std::panic::resume_unwind(p)),
                    None => model_facts(),
                });
                (solids, merge_report, handle_report, shell, surface)
            });
        let surface = surface.map_err(|e| verify::VerifyError::Cgal(e.what().to_string()))?;
        let mut first_shell = Some(first_shell?);
        let mut repairs = 0;
        let (shell, mesh, improve_report, verification) = loop {
            // 2.4 again after a repair.
            let shell = match first_shell.take() {
                Some(shell) => shell,
                None => timed(&mut t.union, || {
                    union::union_solids(&merge::shapes(&solids), threads)
                })?,
            };
            // 2.5: split caps, collapse needles, flip at high valence, and our additions.
            let (mesh, improve_report) = timed(&mut t.improve, || {
                improve_shell(&shell, model, &surface, params, diagonal)
            })?;
            // Ours: check the rounded cage exactly; on failure undo the merges, then grow.
            let verification = timed(&mut t.verify, || {
                verify::verify_on(&mesh, model, Some(&surface), &params.verify)
            })?;
            if verification.passed() || repairs == params.repair.attempts {
                break (shell, mesh, improve_report, verification);
            }
            repairs += 1;
            solids = repaired(solids, &tree, &params.repair);
        };
        // Table 1's figures (4) and ours, on the cage handed out.
        let metrics = timed(&mut t.verify, || {
            metrics::measure_with_genus(
                &mesh,
                model,
                self.model_genus,
                model_volume,
                tree.leaves.len(),
                &verification.vertex_distances,
                diagonal,
                params.verify.hausdorff,
            )
        });
        // Which solid made each vertex and face, within a millionth of the diagonal: far above
        // the outward snapping of the union (2^-24 of the coordinates), far below any feature.
        let provenance = provenance::provenance(&mesh, &solids, 1e-6 * diagonal);
        timings.total = voxelized + start.elapsed().as_secs_f64();

        let info = RunInfo {
            voxel_size: voxels.size,
            voxel_size_coarsened_from: voxels.coarsened_from,
            grid: voxels.dims,
            feature_voxels: voxels.feature_count,
            inner_voxels: voxels.inner_count,
            holes: voxels.holes.clone(),
            tree_nodes: tree.nodes.len(),
            guards_fired: tree.guard_counts(),
            refinement,
            merge: merge_report,
            handles: handle_report,
            improve: improve_report,
            solid_parts: shell.solid_volumes,
            voids_dropped: shell.voids_dropped,
            repairs,
            merged_solids: solids.iter().filter(|s| s.leaves.len() > 1).count(),
            initial_box_diagonal: diagonal,
            parts: None,
        };
        Cage {
            provenance,
            mesh,
            tree,
            solids,
            verification,
            metrics,
            timings,
            info,
        }
        .checked()
    }
}

/// Runs `stage` and adds its wall-clock time to `slot`.
fn timed<T>(slot: &mut f64, stage: impl FnOnce() -> T) -> T {
    let t = Instant::now();
    let out = stage();
    *slot += t.elapsed().as_secs_f64();
    out
}

/// The improvement of the union's shell (2.5), or the shell as it is when it is off. The
/// tightening never takes a vertex nearer than the clearance the verification asks for.
fn improve_shell(
    shell: &Shell,
    model: &Mesh,
    surface: &verify::ModelSurface,
    params: &CageParams,
    diagonal: f64,
) -> Result<(Mesh, Option<ImproveReport>), Error> {
    if !params.improve.enabled {
        return Ok((shell.mesh.clone(), None));
    }
    let improve_params: ImproveParams = params
        .improve
        .kept_clear(params.verify.min_clearance_model_units, diagonal);
    let improved = improve::improve_on(
        &shell.mesh,
        &shell.vertex_corner_of,
        model,
        Some(surface),
        &improve_params,
        diagonal,
    )?;
    Ok((improved.mesh, Some(improved.report)))
}

/// The fillers as solids of the union, each with the leaves of its ring.
fn filler_solids(fillers: &[Filler], tree: &ObbTree) -> Vec<Solid> {
    fillers
        .iter()
        .flat_map(|f| {
            let ring: Vec<usize> = f
                .ring
                .iter()
                .filter_map(|&i| tree.leaves.get(i).copied())
                .collect();
            f.boxes.iter().map(move |&b| Solid {
                shape: merge::Shape::Box(b),
                leaves: Vec::new(),
                fills: ring.clone(),
            })
        })
        .collect()
}

/// The solids of the next attempt after a failed verification: without the merges if there
/// were any (the fillers stay), else every solid grown by `params.growth`.
fn repaired(mut solids: Vec<Solid>, tree: &ObbTree, params: &RepairParams) -> Vec<Solid> {
    if solids.iter().any(|s| s.leaves.len() > 1) {
        let fillers = solids.into_iter().filter(|s| s.leaves.is_empty());
        return merge::unmerged(tree).into_iter().chain(fillers).collect();
    }
    for s in &mut solids {
        s.shape = s.shape.scaled(1.0 + params.growth);
    }
    solids
}

/// Generates a verified cage for `model` (Alg. 1): voxelizes, then [`Voxelized::cage`]. A cage
/// that fails verification is returned only inside [`Error::Unverified`].
pub fn generate_cage(model: &Mesh, params: &CageParams) -> Result<Cage, Error> {
    params.validate()?;
    // 2.1: voxelize in the initial frame and form the point set P; then the rest of Alg. 1.
    Voxelized::new(model, &params.voxel)?.cage(params)
}

/// Hierarchical cages (3.5, Fig. 12): one cage per level, all from one voxelization.
#[derive(Debug)]
pub struct Levels<'m> {
    /// The one voxelization every level was made from.
    pub voxelized: Voxelized<'m>,
    /// One result per level, in the order given: a verified cage, or why the level has none.
    pub cages: Vec<Result<Cage, Error>>,
}

/// Generates one cage per `(eta, varsigma)` level (3.5, Fig. 12), voxelizing once; every other
/// parameter comes from `params`. Every level's parameters are checked before any work, so a
/// bad level fails the whole call. Each level's cage is the one [`generate_cage`] gives with
/// that level's thresholds, and its `timings.voxelize` is the shared voxelization's time (in
/// every level, so count it once when summing over levels).
///
/// With `improve.threads` 2 or more and several levels, two levels are made at once, each on
/// its own thread with a one-thread flow (ours): the cages are the same, byte for byte, since
/// the flow's moves do not depend on its threads, and the octopus's two levels of Fig. 12 take
/// about the time of the slower one instead of the sum.
pub fn generate_levels<'m>(
    model: &'m Mesh,
    params: &CageParams,
    levels: &[(f64, f64)],
) -> Result<Levels<'m>, Error> {
    let per_level: Vec<CageParams> = levels.iter().map(|&l| params.with_level(l)).collect();
    for p in &per_level {
        p.validate()?;
    }
    let voxelized = Voxelized::new(model, &params.voxel)?;
    let cages = if per_level.len() > 1 && params.improve.threads >= 2 {
        side_by_side(&voxelized, &per_level)
    } else {
        per_level.iter().map(|p| voxelized.cage(p)).collect()
    };
    Ok(Levels { voxelized, cages })
}

/// Each level's cage from `voxelized`, two at a time: two threads take the levels in order,
/// each the next one left, each level's flow on one thread.
fn side_by_side(voxelized: &Voxelized, per_level: &[CageParams]) -> Vec<Result<Cage, Error>> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let next = AtomicUsize::new(0);
    // The levels one thread made, by index.
    let take_levels = || {
        let mut made = Vec::new();
        loop {
            let k = next.fetch_add(1, Ordering::Relaxed);
            let Some(params) = per_level.get(k) else {
                return made;
            };
            let mut one = params.clone();
            one.improve.threads = 1;
            made.push((k, voxelized.cage(&one)));
        }
    };
    let mut made: Vec<(usize, Result<Cage, Error>)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..2).map(|_| scope.spawn(take_levels)).collect();
        // A level that panicked panics here, with its own message, as it would in turn.
        workers
            .into_iter()
            .flat_map(|w| {
                w.join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            })
            .collect()
    });
    made.sort_by_key(|&(k, _)| k);
    made.into_iter().map(|(_, cage)| cage).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io;
    use crate::testshapes::{boxes, cuboid};
    use tree::Outcome;

    fn params(resolution: u32) -> CageParams {
        CageParams {
            voxel: VoxelParams {
                size: voxel::VoxelSize::Resolution(resolution),
                ..Default::default()
            },
            ..Default::default()
        }
    }

    #[test]
    fn a_cube_gives_one_obb() {
        let cage = generate_cage(&cuboid([0.0; 3], [1.0; 3]), &params(16)).unwrap();
        assert_eq!(
            cage.tree.leaves.len(),
            1,
            "outcomes: {:?}",
            cage.tree
                .nodes
                .iter()
                .map(|n| n.outcome)
                .collect::<Vec<_>>()
        );
        assert_eq!(cage.mesh.positions().len(), 8);
        assert!(cage.verification.passed());
    }

    #[test]
    fn a_dumbbell_splits_at_its_neck() {
        // Two 2x2x2 blocks joined by a thin 2-long bar along x, neck centred at x = 3.
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [2.0, 2.0, 2.0]),
            ([1.9, 0.8, 0.8], [4.1, 1.2, 1.2]),
            ([4.0, 0.0, 0.0], [6.0, 2.0, 2.0]),
        ]);
        let cage = generate_cage(&model, &params(48)).unwrap();
        let root = &cage.tree.nodes[0];
        match root.outcome {
            Outcome::SplitAtJump {
                axis: 0, position, ..
            } => {
                // The root box is centred at x = 3; the neck spans x in [2, 4].
                assert!(
                    position.abs() < 1.0,
                    "split at {position} from the centre, outside the neck"
                );
            }
            other => panic!("root was not split at a jump along its long axis: {other:?}"),
        }
        assert!(
            cage.verification.passed(),
            "{:?}",
            cage.verification.failures()
        );
    }

    #[test]
    fn an_l_splits_at_its_corner() {
        // A 6x1x1 bar along x with a 1x4x1 bar standing on its end at x in [0, 1].
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 0.0, 0.0], [1.0, 5.0, 1.0]),
        ]);
        let cage = generate_cage(&model, &params(48)).unwrap();
        assert!(cage.tree.leaves.len() >= 2);
        // Some split separates the two arms: a leaf holds the foot's far end and no point of
        // the upright's top, and the boxes are tight: the cage is far smaller than the L's box.
        let ratio = cage.metrics.volume_ratio.unwrap();
        assert!(
            ratio < 2.5,
            "volume ratio {ratio}: the arms were not separated"
        );
        assert!(
            cage.verification.passed(),
            "{:?}",
            cage.verification.failures()
        );
    }

    #[test]
    fn a_frame_of_four_separate_bars_gets_a_cage_without_its_hole() {
        // Four closed bars overlapping at the corners of a square: each is genus 0, so the
        // frame's hole is a handle the model's surfaces do not have, and the cage spans it.
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 5.0, 0.0], [6.0, 6.0, 1.0]),
            ([0.0, 0.0, 0.0], [1.0, 6.0, 1.0]),
            ([5.0, 0.0, 0.0], [6.0, 6.0, 1.0]),
        ]);
        let cage = generate_cage(&model, &params(48)).unwrap();
        assert_eq!(cage.metrics.model_genus, Some(0));
        assert_eq!(cage.metrics.cage_genus, 0, "{:?}", cage.info.handles);
        assert!(cage.info.handles.fillers >= 1, "{:?}", cage.info.handles);
        assert!(cage
            .solids
            .iter()
            .any(|s| s.leaves.is_empty() && !s.fills.is_empty()));
        // Kept, the hole stays: the boxes follow the bars around it.
        let mut keep = params(48);
        keep.handles.enabled = false;
        let holed = generate_cage(&model, &keep).unwrap();
        assert_eq!(holed.metrics.cage_genus, 1, "{:?}", holed.info.handles);
        assert!(holed.verification.passed() && cage.verification.passed());
    }

    #[test]
    fn the_same_input_gives_the_same_cage() {
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 0.0, 0.0], [1.0, 5.0, 1.0]),
        ]);
        let a = generate_cage(&model, &params(32)).unwrap();
        let b = generate_cage(&model, &params(32)).unwrap();
        assert_eq!(a.mesh, b.mesh);
    }

    #[test]
    fn levels_share_one_voxelization_and_match_single_runs() {
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 0.0, 0.0], [1.0, 5.0, 1.0]),
        ]);
        let levels = [(0.75, 0.3), (0.8, 0.6)];
        let run = generate_levels(&model, &params(32), &levels).unwrap();
        assert_eq!(run.cages.len(), 2);
        for (level, result) in levels.iter().zip(&run.cages) {
            let cage = result.as_ref().unwrap();
            // Every level reports the one voxelization: its very time and grid.
            assert_eq!(
                cage.timings.voxelize.to_bits(),
                run.voxelized.seconds().to_bits(),
                "level {level:?}: voxelize time"
            );
            assert_eq!(cage.info.grid, run.voxelized.voxels().dims);
            assert_eq!(cage.info.inner_voxels, run.voxelized.voxels().inner_count);
            let single = generate_cage(&model, &params(32).with_level(*level)).unwrap();
            assert_eq!(
                io::encode_mesh(&cage.mesh, io::Format::Obj),
                io::encode_mesh(&single.mesh, io::Format::Obj),
                "level {level:?}: the cage differs from generate_cage's"
            );
        }
    }

    #[test]
    fn a_bad_level_fails_the_whole_call() {
        let model = cuboid([0.0; 3], [1.0; 3]);
        for level in [(1.5, 0.3), (0.75, 0.0), (f64::NAN, 0.5)] {
            match generate_levels(&model, &params(16), &[(0.75, 0.5), level]) {
                Err(e) => assert!(e.is_input_error(), "{level:?}: {e}"),
                Ok(_) => panic!("{level:?} was accepted"),
            }
        }
    }

    #[test]
    fn the_paper_profile_runs_none_of_our_steps() {
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 0.0, 0.0], [1.0, 5.0, 1.0]),
        ]);
        let paper = CageParams::paper();
        assert_eq!(paper.profile, Profile::Paper);
        assert_eq!(CageParams::ours(), CageParams::default());
        let cage = generate_cage(&model, &paper).unwrap();
        let report = cage
            .info
            .improve
            .as_ref()
            .expect("the paper improves the mesh");
        assert_eq!(report.moves, 0, "the tightening is ours");
        assert!(cage.verification.passed());
        // The paper's voxel size: the minimum distance between two vertices of the L (1).
        assert_eq!(cage.info.voxel_size, 1.0);
    }

    #[test]
    fn refining_a_cage_keeps_its_other_boxes_and_matches_the_params_route() {
        // Fig. 18 on the L: one leaf sliced further, from a cage's tree and from the params.
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 0.0, 0.0], [1.0, 5.0, 1.0]),
        ]);
        let voxelized = Voxelized::new(&model, &params(32).voxel).unwrap();
        let before = voxelized.cage(&params(32)).unwrap();
        let target = before.tree.leaves[0];
        let mut refined_params = params(32);
        refined_params.refine = RefineParams {
            leaves: vec![target],
            ..Default::default()
        };
        let after = voxelized.refine(&before.tree, &refined_params).unwrap();
        assert!(
            after.verification.passed(),
            "{:?}",
            after.verification.failures()
        );
        assert_eq!(after.metrics.obbs, before.metrics.obbs + 1);
        let refinement = after.info.refinement.as_ref().expect("a refinement report");
        assert_eq!(refinement.refined[0].id, target);
        for (i, &id) in before.tree.leaves.iter().enumerate().skip(1) {
            let j = after.tree.leaves.iter().position(|&l| l == id).unwrap();
            assert_eq!(
                format!("{:?}", before.tree.boxes[i]),
                format!("{:?}", after.tree.boxes[j]),
                "leaf {id}: its box changed"
            );
        }
        // The same refinement asked for in the parameters gives the same cage.
        let direct = generate_cage(&model, &refined_params).unwrap();
        assert_eq!(
            io::encode_mesh(&direct.mesh, io::Format::Obj),
            io::encode_mesh(&after.mesh, io::Format::Obj)
        );
        // An id that is no leaf is the input's fault, and says which ids are.
        let mut unknown = refined_params.clone();
        unknown.refine.leaves = vec![0];
        match voxelized.refine(&before.tree, &unknown) {
            Err(e) => {
                assert!(e.is_input_error(), "{e}");
                assert!(e.to_string().contains(&target.to_string()), "{e}");
            }
            Ok(_) => panic!("the root was refined as a leaf"),
        }
    }

    #[test]
    fn other_voxel_params_are_refused() {
        let model = cuboid([0.0; 3], [1.0; 3]);
        let voxelized = Voxelized::new(&model, &params(16).voxel).unwrap();
        assert!(matches!(
            voxelized.cage(&params(24)),
            Err(Error::VoxelParamsMismatch)
        ));
    }
}
