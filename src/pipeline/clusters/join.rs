//! The clusters' cages joined into one cage of the whole model: each cluster's tree, solids
//! and provenance shifted to their place in the joined cage, their reports added up, and the
//! joined cage verified and measured as one against the whole model.

use super::plan::Share;
use crate::error::Error;
use crate::mesh::Mesh;
use crate::pipeline::recipe::Clock;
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
/// The tree ids are every cluster's nodes before refinement in turn, then the refinements'
/// nodes; the vertices, triangles and solids are every cluster's in turn.
pub(super) fn join(
    model: &Mesh,
    done: Vec<Done>,
    params: &CageParams,
    parts: usize,
    clock: Clock,
) -> Result<Cage, Error> {
    let base_total: usize = done.iter().map(|d| d.base_nodes).sum();
    let mut tree = ObbTree {
        nodes: Vec::new(),
        leaves: Vec::new(),
        boxes: Vec::new(),
        leaf_cells: Vec::new(),
        leaf_vertices: Vec::new(),
    };
    let (mut positions, mut triangles) = (Vec::new(), Vec::new());
    let mut solids: Vec<Solid> = Vec::new();
    let mut provenance = Provenance::default();
    let mut timings = Timings::default();
    let mut clusters = Vec::with_capacity(done.len());
    let mut refinement: Option<Refinement> = None;
    let (mut leaves_before, mut leaves_after) = (0, 0);
    let mut shift = NodeShift {
        base: 0,
        first: 0,
        first_added: base_total,
    };
    for d in &done {
        let cage = &d.cage;
        shift.base = d.base_nodes;
        let at = Offsets {
            node: shift.first,
            base_nodes: d.base_nodes,
            cage_vertex: positions.len(),
            cage_triangle: triangles.len(),
        };
        tree += cage.tree.shifted(&shift, &d.grid.cluster.vertices);
        let vertex_base = positions.len() as u32;
        positions.extend_from_slice(cage.mesh.positions());
        triangles.extend(
            cage.mesh
                .triangles()
                .iter()
                .map(|t| t.map(|v| v + vertex_base)),
        );
        provenance += cage.provenance.shifted(solids.len() as u32);
        solids.extend(cage.solids.iter().map(|s| s.shifted(&shift)));
        timings += &cage.timings;
        let refined = cage.info.refinement.as_ref();
        leaves_before += refined.map_or(cage.tree.leaves.len(), |r| r.leaves_before);
        leaves_after += cage.tree.leaves.len();
        if let Some(r) = refined.map(|r| r.shifted(&shift)) {
            match &mut refinement {
                Some(joined) => *joined += r,
                None => refinement = Some(r),
            }
        }
        clusters.push(cluster_info(
            cage,
            &d.grid.mesh,
            d.grid.cluster.parts.len(),
            &at,
            d.grid.merged.clone(),
            d.share.max_vertices,
            d.share.min_vertices,
        ));
        shift.first += d.base_nodes;
        shift.first_added += cage.tree.nodes.len() - d.base_nodes;
    }
    // Clusters without a refinement count their leaves too.
    if let Some(r) = &mut refinement {
        r.leaves_before = leaves_before;
        r.leaves_after = leaves_after;
        r.refined.sort_by_key(|l| l.id);
        r.refused.sort_by_key(|l| l.id);
    }
    debug_assert!(tree.nodes.iter().enumerate().all(|(i, n)| n.id == i));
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
        ModelContext::new(model, model.genus(), diagonal)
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

/// The run facts of the clusters' cages added up: counts summed, the finest cluster's grid.
fn joined_info(done: &[Done]) -> RunInfo {
    let (first, rest) = done.split_first().expect("at least two clusters");
    let mut info = first.cage.info.clone();
    for d in rest {
        info += &d.cage.info;
    }
    info
}
