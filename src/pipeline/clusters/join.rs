//! The clusters' cages joined into one cage of the whole model: each cluster's tree, solids
//! and provenance shifted to their place in the joined cage, their reports added up, and the
//! joined cage verified and measured as one against the whole model.

use super::plan::Share;
use crate::error::Error;
use crate::mesh::Mesh;
use crate::pipeline::recipe::Clock;
use crate::pipeline::report::Budget;
use crate::pipeline::voxelized::ClusterGrid;
use crate::pipeline::{timed, Cage, CageParams, ClusterInfo, PartsInfo, RunInfo, Timings};
use crate::stages::merge::Solid;
use crate::stages::metrics;
use crate::stages::model::ModelContext;
use crate::stages::provenance::Provenance;
use crate::stages::tree::{NodeShift, ObbTree, Refinement};
use crate::stages::verify;
use crate::stages::voxel::{self, parts::Parts};
use std::sync::Arc;

/// Where a cluster's tree nodes and cage elements sit in the joined cage.
struct Offsets {
    /// Tree id of the cluster's first node.
    node: usize,
    /// The cluster's nodes before any refinement.
    base_nodes: usize,
    /// The cluster's first cage vertex.
    cage_vertex: usize,
    /// The cluster's first cage triangle.
    cage_triangle: usize,
}

/// The nodes `tree` had before `refinement` added its own (all of them without one).
fn nodes_before_refinement(tree: &ObbTree, refinement: Option<&Refinement>) -> usize {
    refinement
        .into_iter()
        .flat_map(|r| &r.refined)
        .flat_map(|l| tree.nodes[l.id].children.iter().copied())
        .min()
        .unwrap_or(tree.nodes.len())
}

/// The report entry of one cluster's cage (`cluster` is the cluster's own mesh).
fn cluster_info(
    cage: &Cage,
    cluster: &Mesh,
    parts: usize,
    at: &Offsets,
    merged: Vec<String>,
    max_vertices: Option<u32>,
    min_vertices: Option<u32>,
) -> ClusterInfo {
    ClusterInfo {
        parts,
        model_vertices: cluster.positions().len(),
        model_triangles: cluster.triangles().len(),
        voxel_size: cage.info.voxel_size,
        grid: cage.info.grid,
        initial_box_diagonal: cage.info.initial_box_diagonal,
        first_node: at.node,
        tree_nodes_before_refinement: at.base_nodes,
        obbs: cage.tree.leaves.len(),
        first_cage_vertex: at.cage_vertex,
        cage_vertices: cage.mesh.positions().len(),
        first_cage_triangle: at.cage_triangle,
        cage_triangles: cage.mesh.triangles().len(),
        max_vertices,
        min_vertices,
        volume_ratio: cage.metrics.volume_ratio,
        merged,
    }
}

/// `cage`, of the whole model on one grid, with `info.parts` saying so when the model has
/// several parts (`merged`: why clusters were merged into the one grid).
pub(crate) fn with_parts_info(
    cage: Result<Cage, Error>,
    model: &Mesh,
    parts: usize,
    rule: Parts,
    merged: Vec<String>,
) -> Result<Cage, Error> {
    if parts <= 1 {
        return cage;
    }
    let add = |cage: &mut Cage| {
        let merged = match rule {
            Parts::OneGrid => vec!["one grid for the whole model (parts: one_grid)".into()],
            Parts::Clusters { .. } => merged.clone(),
        };
        let at = Offsets {
            node: 0,
            base_nodes: nodes_before_refinement(&cage.tree, cage.info.refinement.as_ref()),
            cage_vertex: 0,
            cage_triangle: 0,
        };
        let info = cluster_info(cage, model, parts, &at, merged, None, None);
        cage.info.parts = Some(PartsInfo {
            parts,
            rule,
            clusters: vec![info],
        });
    };
    match cage {
        Ok(mut cage) => {
            add(&mut cage);
            Ok(cage)
        }
        Err(Error::Unverified {
            attempts,
            failures,
            mut cage,
        }) => {
            add(&mut cage);
            Err(Error::Unverified {
                attempts,
                failures,
                cage,
            })
        }
        Err(e) => Err(e),
    }
}

/// One cluster's cage, ready to be joined: its grid, its tree's nodes before any refinement
/// and its share of the refinement and the budget.
pub(super) struct Done {
    pub(super) grid: Arc<ClusterGrid>,
    pub(super) base_nodes: usize,
    pub(super) share: Share,
    pub(super) cage: Cage,
}

/// The clusters' cages joined into one cage of the whole model, verified and measured as one.
pub(super) fn join(
    model: &Mesh,
    done: Vec<Done>,
    params: &CageParams,
    parts: usize,
    clock: Clock,
) -> Result<Cage, Error> {
    let mut joined = Joined::new(done.iter().map(|d| d.base_nodes).sum());
    for d in &done {
        joined.add(d);
    }
    let refinement = joined.refinement();
    debug_assert!(joined.tree.nodes.iter().enumerate().all(|(i, n)| n.id == i));
    let Joined {
        tree,
        positions,
        triangles,
        solids,
        provenance,
        mut timings,
        clusters,
        ..
    } = joined;
    let mesh = Mesh::new(positions, triangles).expect("the clusters' cages are valid meshes");
    // The joined cage, checked as one against the whole model, and measured on its scale.
    let diagonal = voxel::initial_box(model).map_or_else(
        |_| {
            done.iter()
                .map(|d| d.cage.info.initial_box_diagonal)
                .fold(0.0, f64::max)
        },
        |b| b.diagonal(),
    );
    let t = &mut timings;
    let whole = timed(&mut t.verify, || {
        ModelContext::new(
            model,
            model.genus(),
            diagonal,
            params.execution.threads,
            Some(&params.verify.gaps),
            params.execution.control.cancel.as_ref(),
        )
    })?;
    let verification = timed(&mut t.verify, || {
        verify::verify_in(&mesh, &whole, &params.verify)
    })?;
    let metrics = timed(&mut t.verify, || {
        let distances = &verification.vertex_distances;
        let obbs = tree.leaves.len();
        metrics::measure_in(&mesh, &whole, obbs, distances, params.verify.hausdorff)
    });
    timings.voxelize = done.iter().map(|d| d.grid.grid.seconds()).sum();
    timings.total = clock.voxelized + clock.start.elapsed().as_secs_f64();
    let mut info = joined_info(&done);
    info.tree_nodes = tree.nodes.len();
    info.refinement = refinement;
    info.initial_box_diagonal = diagonal;
    info.budget = Budget::of(params.improve.max_vertices, mesh.positions().len());
    info.parts = Some(PartsInfo {
        parts,
        rule: params.voxel.parts,
        clusters,
    });
    Cage {
        mesh,
        tree,
        solids,
        verification,
        provenance,
        metrics,
        timings,
        info,
    }
    .checked()
}

/// The clusters' cages joined so far: the tree ids are every cluster's nodes before refinement
/// in turn, then the refinements' nodes; the vertices, triangles and solids every cluster's in
/// turn.
struct Joined {
    tree: ObbTree,
    positions: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
    solids: Vec<Solid>,
    provenance: Provenance,
    timings: Timings,
    /// The clusters' refinements, when any cluster has one.
    refinement: Option<Refinement>,
    /// Leaves of every cluster's tree before and after its refinement (if it has one).
    leaves_before: usize,
    /// See `leaves_before`.
    leaves_after: usize,
    clusters: Vec<ClusterInfo>,
    /// Where the next cluster's nodes go.
    shift: NodeShift,
}

impl Joined {
    /// Nothing joined yet, of clusters whose trees have `base_total` nodes before refinement.
    fn new(base_total: usize) -> Joined {
        Joined {
            tree: ObbTree {
                nodes: Vec::new(),
                leaves: Vec::new(),
                boxes: Vec::new(),
                leaf_cells: Vec::new(),
                leaf_vertices: Vec::new(),
            },
            positions: Vec::new(),
            triangles: Vec::new(),
            solids: Vec::new(),
            provenance: Provenance::default(),
            timings: Timings::default(),
            refinement: None,
            leaves_before: 0,
            leaves_after: 0,
            clusters: Vec::new(),
            shift: NodeShift {
                base: 0,
                first: 0,
                first_added: base_total,
            },
        }
    }

    /// Adds cluster `d`'s cage after the others, each part shifted to its place.
    fn add(&mut self, d: &Done) {
        let cage = &d.cage;
        let shift = NodeShift {
            base: d.base_nodes,
            ..self.shift
        };
        let at = Offsets {
            node: shift.first,
            base_nodes: d.base_nodes,
            cage_vertex: self.positions.len(),
            cage_triangle: self.triangles.len(),
        };
        self.tree += cage.tree.shifted(&shift, &d.grid.cluster.vertices);
        let vertex_base = self.positions.len() as u32;
        self.positions.extend_from_slice(cage.mesh.positions());
        let triangles = cage.mesh.triangles().iter();
        self.triangles
            .extend(triangles.map(|t| t.map(|v| v + vertex_base)));
        self.provenance += cage.provenance.shifted(self.solids.len() as u32);
        self.solids
            .extend(cage.solids.iter().map(|s| s.shifted(&shift)));
        self.timings += &cage.timings;
        self.add_refinement(cage, &shift);
        self.clusters.push(cluster_info(
            cage,
            &d.grid.mesh,
            d.grid.cluster.parts.len(),
            &at,
            d.grid.merged.clone(),
            d.share.max_vertices,
            d.share.min_vertices,
        ));
        self.shift.first += d.base_nodes;
        self.shift.first_added += cage.tree.nodes.len() - d.base_nodes;
    }

    /// Adds the refinement of `cage`, shifted, and counts its leaves.
    fn add_refinement(&mut self, cage: &Cage, shift: &NodeShift) {
        let (own, leaves) = (cage.info.refinement.as_ref(), cage.tree.leaves.len());
        self.leaves_before += own.map_or(leaves, |r| r.leaves_before);
        self.leaves_after += leaves;
        if let Some(r) = own.map(|r| r.shifted(shift)) {
            match &mut self.refinement {
                Some(joined) => *joined += r,
                None => self.refinement = Some(r),
            }
        }
    }

    /// The joined refinement, when any cluster has one: its leaves counted over every cluster
    /// (those without a refinement too), its leaves in id order.
    fn refinement(&mut self) -> Option<Refinement> {
        let mut r = self.refinement.take()?;
        r.leaves_before = self.leaves_before;
        r.leaves_after = self.leaves_after;
        r.refined.sort_by_key(|l| l.id);
        r.refused.sort_by_key(|l| l.id);
        Some(r)
    }
}

/// The run facts of the clusters' cages added up: counts summed, the finest cluster's grid.
fn joined_info(done: &[Done]) -> RunInfo {
    let (first, rest) = done.split_first().expect("at least two clusters");
    let mut info = first.cage.info.clone();
    for d in rest {
        info += &d.cage.info;
    }
    info
}
