//! The pipeline on a model whose parts lie far apart (ours): one grid per cluster of parts
//! ([`crate::stages::voxel::parts`]), each cluster's cage made by the stages as any model's
//! is, and the cages joined into one cage, verified as one against the whole model.
//!
//! Clusters are run again as one where that is needed for a good cage: a cluster that cannot
//! be voxelized or caged on its own goes with the nearest cluster, and clusters whose cages'
//! bounding boxes meet (grown by half the clearance the verification asks for) are merged. Once
//! no two boxes meet, no cage can cross another or come near another cluster's parts, so the
//! joined cage verifies when each cluster's does; it is verified all the same.

mod join;
mod plan;

pub(crate) use join::with_parts_info;
pub(crate) use plan::{voxelize, ClusterVoxels};

use super::backend::Backends;
use super::recipe::{self, Clock, Stages, Start};
use super::voxelized::ClusterGrid;
use super::{Cage, CageParams};
use crate::error::Error;
use crate::mesh::Mesh;
use crate::stages::tree::ObbTree;
use join::Done;
use plan::{bounds, meeting, nearest, regroup, shares, Share};
use std::sync::Arc;
use std::time::Instant;

/// The cage of a model on several grids (see [`super::Voxelized::cage`]): `groups` are the
/// clusters' grids, `parts` the model's part count, `clock` when the run began; every cluster's
/// cage is made with `backends`.
pub(super) fn cage(
    model: &Mesh,
    mut groups: Vec<Arc<ClusterGrid>>,
    voxels: &ClusterVoxels,
    params: &CageParams,
    backends: &Backends,
    parts: usize,
    clock: Clock,
) -> Result<Cage, Error> {
    // Trees and cages already made, by grid: a merge leaves the other clusters' as they were.
    let mut trees: Vec<(Arc<ClusterGrid>, ObbTree, f64)> = Vec::new();
    let mut cages: Vec<(Arc<ClusterGrid>, Share, Result<Cage, Error>)> = Vec::new();
    loop {
        if groups.len() == 1 {
            // Merged down to one grid: the whole model, as on one grid from the start.
            let g = &groups[0];
            let stages = Stages::new(&g.grid, &g.mesh, params, backends, clock);
            let cage = recipe::cage(stages, Start::Build);
            return with_parts_info(cage, model, parts, params.voxel.parts, g.merged.clone());
        }
        // 2.2, 2.3: every cluster's tree (a cluster without one goes with the nearest).
        let mut failed = None;
        for (k, g) in groups.iter().enumerate() {
            if trees.iter().any(|(t, _, _)| Arc::ptr_eq(t, g)) {
                continue;
            }
            let mut seconds = 0.0;
            match params
                .execution
                .control
                .stage("tree", &mut seconds, || g.grid.tree(params))?
            {
                Ok(tree) => trees.push((g.clone(), tree, seconds)),
                Err(e) if e.is_input_error() => return Err(e),
                Err(e) => {
                    failed = Some((k, format!("no tree ({e})")));
                    break;
                }
            }
        }
        if let Some((k, why)) = failed {
            groups = merge_with_nearest(model, groups, k, &why, voxels)?;
            continue;
        }
        let tree_of = |g: &Arc<ClusterGrid>| {
            let (_, tree, seconds) = trees
                .iter()
                .find(|(t, _, _)| Arc::ptr_eq(t, g))
                .expect("every group has its tree");
            (tree, *seconds)
        };
        let base: Vec<&ObbTree> = groups.iter().map(|g| tree_of(g).0).collect();
        let shares = shares(params, &base)?;
        // Every cluster's cage, from the tree on.
        for (k, g) in groups.iter().enumerate() {
            let cached = cages
                .iter()
                .any(|(c, share, _)| Arc::ptr_eq(c, g) && *share == shares[k]);
            if cached {
                continue;
            }
            cages.retain(|(c, _, _)| !Arc::ptr_eq(c, g));
            let (tree, seconds) = tree_of(g);
            let result = cluster_cage(g, tree, seconds, &shares[k], params, backends);
            if let Err(Error::Cancelled) = result {
                return Err(Error::Cancelled);
            }
            cages.push((g.clone(), shares[k].clone(), result));
        }
        let result_of = |g: &Arc<ClusterGrid>| {
            &cages
                .iter()
                .find(|(c, _, _)| Arc::ptr_eq(c, g))
                .expect("every group has its cage")
                .2
        };
        // A cluster whose cage failed goes with the nearest; clusters whose cages meet, together.
        let failed = groups
            .iter()
            .enumerate()
            .find_map(|(k, g)| match result_of(g) {
                Ok(_) => None,
                Err(Error::Unverified { failures, .. }) => Some((
                    k,
                    format!("its cage failed verification ({})", failures.join(", ")),
                )),
                Err(e) => Some((k, format!("no cage ({e})"))),
            });
        if let Some((k, why)) = failed {
            if let Err(e) = result_of(&groups[k]) {
                if e.is_input_error() {
                    let (_, _, result) = cages
                        .into_iter()
                        .find(|(c, _, _)| Arc::ptr_eq(c, &groups[k]))
                        .expect("the failed group's cage");
                    return result;
                }
            }
            groups = merge_with_nearest(model, groups, k, &why, voxels)?;
            continue;
        }
        let boxes: Vec<[[f64; 3]; 2]> = groups
            .iter()
            .map(|g| match result_of(g) {
                Ok(cage) => bounds(&cage.mesh, 0.5 * params.verify.min_clearance_model_units),
                Err(_) => unreachable!("every cage passed"),
            })
            .collect();
        let sets = meeting(&boxes);
        if !sets.is_empty() {
            let sets = sets
                .into_iter()
                .map(|set| {
                    let names: Vec<String> = set
                        .iter()
                        .map(|&k| groups[k].cluster.vertices[0].to_string())
                        .collect();
                    let why = format!(
                        "the bounding boxes of the cages of the clusters of model vertices {} met: run as one",
                        names.join(", ")
                    );
                    (set, why)
                })
                .collect();
            groups = regroup(model, groups, sets, voxels)?;
            continue;
        }
        let mut done = Vec::new();
        for (k, g) in groups.iter().enumerate() {
            let at = cages
                .iter()
                .position(|(c, _, _)| Arc::ptr_eq(c, g))
                .expect("every group has its cage");
            let (_, share, result) = cages.swap_remove(at);
            done.push(Done {
                grid: g.clone(),
                base_nodes: base[k].nodes.len(),
                share,
                cage: result.expect("every cage passed"),
            });
        }
        return join::join(model, done, params, parts, clock);
    }
}

/// Group `k` merged with the nearest group, because of `why`, and voxelized again.
fn merge_with_nearest(
    model: &Mesh,
    groups: Vec<Arc<ClusterGrid>>,
    k: usize,
    why: &str,
    voxels: &ClusterVoxels,
) -> Result<Vec<Arc<ClusterGrid>>, Error> {
    let j = nearest(&groups, k);
    let why = format!(
        "the cluster of model vertex {}: {why}; merged with the nearest, of model vertex {}",
        groups[k].cluster.vertices[0], groups[j].cluster.vertices[0]
    );
    regroup(model, groups, vec![(vec![k, j], why)], voxels)
}

/// One cluster's cage from its tree (built in `tree_seconds`): refined, merged, united,
/// improved and verified against the cluster's own mesh, with its share of the refinement and
/// the budget.
fn cluster_cage(
    g: &ClusterGrid,
    tree: &ObbTree,
    tree_seconds: f64,
    share: &Share,
    params: &CageParams,
    backends: &Backends,
) -> Result<Cage, Error> {
    let mut p = params.clone();
    p.refine = share.refine.clone();
    p.improve.max_vertices = share.max_vertices;
    p.improve.min_vertices = share.min_vertices;
    let clock = Clock {
        voxelized: g.grid.seconds(),
        start: Instant::now(),
    };
    recipe::cage(
        Stages::new(&g.grid, &g.mesh, &p, backends, clock),
        Start::Built(tree, tree_seconds),
    )
}
