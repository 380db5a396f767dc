//! The pipeline on a model whose parts lie far apart (ours): one grid per cluster of parts
//! ([`crate::stages::voxel::parts`]), each cluster's cage made by the stages as any model's
//! is, and the cages joined into one cage, verified as one against the whole model.
//!
//! Clusters are run again as one where that is needed for a good cage: a cluster that cannot
//! be voxelized or caged on its own goes with the nearest cluster, and clusters whose cages'
//! bounding boxes meet (grown by half the clearance the verification asks for) are merged. Once
//! no two boxes meet, no cage can cross another or come near another cluster's parts, so the
//! joined cage verifies when each cluster's does; it is verified all the same.

use super::{timed, Cage, CageParams, ClusterGrid, ClusterInfo, Grid, PartsInfo, RunInfo, Timings};
use crate::error::Error;
use crate::mesh::Mesh;
use crate::stages::handles::HandleReport;
use crate::stages::improve::{ImproveReport, Quality};
use crate::stages::merge::{MergeReport, Solid};
use crate::stages::metrics;
use crate::stages::provenance::Provenance;
use crate::stages::tree::{
    ObbTree, RefineParams, RefinedLeaf, Refinement, RefusedLeaf, TreeError, TreeNode,
};
use crate::stages::verify;
use crate::stages::voxel::parts::{voxel_floor, Cluster, Parts};
use crate::stages::voxel::{self, Holes, VoxelError, VoxelParams, VoxelSize};
use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Instant;

/// How the clusters are voxelized: the voxel parameters, and the floor on the voxel edge that
/// keeps their grids within the cell budget ([`Parts::Clusters`]), set once from the clusters
/// as found and kept for any merged later.
#[derive(Debug, Clone)]
pub(super) struct ClusterVoxels {
    params: VoxelParams,
    floor: Option<f64>,
}

impl ClusterVoxels {
    /// The floor for the clusters of `todo`, under `params`.
    pub(super) fn new(
        model: &Mesh,
        todo: &[(Cluster, Vec<String>)],
        params: &VoxelParams,
    ) -> ClusterVoxels {
        let meshes: Vec<Mesh> = todo.iter().map(|(c, _)| c.mesh(model)).collect();
        let whole = match params.size {
            VoxelSize::Resolution(n) => voxel::initial_box(model).map_or(f64::INFINITY, |b| {
                2.0 * b.half_extents().iter().cloned().fold(0.0, f64::max) / n as f64
            }),
            _ => f64::INFINITY,
        };
        ClusterVoxels {
            params: params.clone(),
            floor: voxel_floor(&meshes, params, whole),
        }
    }

    /// The voxel parameters of the cluster `mesh`: its own edge by the resolution, or the
    /// floor where that is coarser.
    fn of(&self, mesh: &Mesh) -> VoxelParams {
        let (Some(floor), VoxelSize::Resolution(n)) = (self.floor, self.params.size) else {
            return self.params.clone();
        };
        let own = voxel::initial_box(mesh)
            .map(|b| 2.0 * b.half_extents().iter().cloned().fold(0.0, f64::max) / n as f64);
        match own {
            Ok(own) if own < floor => VoxelParams {
                size: VoxelSize::ModelUnits(floor),
                ..self.params.clone()
            },
            _ => self.params.clone(),
        }
    }
}

/// Voxelizes the clusters of `todo` (each with why it was merged from others) beside the grids
/// of `done`; a cluster that cannot be voxelized on its own (flat, too few points) is merged
/// with the nearest other cluster and voxelized again. Returns every grid, ordered by the
/// smallest vertex of its cluster. Other voxelization errors, and one of the last cluster
/// left, are returned as they are.
pub(super) fn voxelize(
    model: &Mesh,
    mut done: Vec<Arc<ClusterGrid>>,
    todo: Vec<(Cluster, Vec<String>)>,
    params: &ClusterVoxels,
) -> Result<Vec<Arc<ClusterGrid>>, Error> {
    let mut todo: VecDeque<(Cluster, Vec<String>)> = todo.into();
    while let Some((cluster, merged)) = todo.pop_front() {
        let mesh = cluster.mesh(model);
        let e = match Grid::new(&mesh, &params.of(&mesh)) {
            Ok(grid) => {
                done.push(Arc::new(ClusterGrid {
                    cluster,
                    mesh,
                    grid,
                    merged,
                }));
                continue;
            }
            Err(e) => e,
        };
        let alone = matches!(
            e,
            Error::Voxel(
                VoxelError::Flat { .. }
                    | VoxelError::TooFewPoints(_)
                    | VoxelError::NoVertexDistance
            )
        );
        // The nearest other cluster, voxelized or not (ties to the smaller first vertex).
        let gap = |c: &Cluster| (cluster.gap_to(c), c.vertices[0]);
        let nearest_done = (0..done.len()).min_by(|&a, &b| {
            let (x, y) = (gap(&done[a].cluster), gap(&done[b].cluster));
            x.0.total_cmp(&y.0).then(x.1.cmp(&y.1))
        });
        let nearest_todo = (0..todo.len()).min_by(|&a, &b| {
            let (x, y) = (gap(&todo[a].0), gap(&todo[b].0));
            x.0.total_cmp(&y.0).then(x.1.cmp(&y.1))
        });
        let better = |d: usize, t: usize| {
            let (x, y) = (gap(&done[d].cluster), gap(&todo[t].0));
            x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).is_le()
        };
        let (other, other_merged) = match (alone, nearest_done, nearest_todo) {
            (false, _, _) | (true, None, None) => return Err(e),
            (true, Some(d), t) if t.map_or(true, |t| better(d, t)) => {
                let g = done.remove(d);
                (g.cluster.clone(), g.merged.clone())
            }
            (true, _, Some(t)) => todo.remove(t).expect("an index in range"),
            (true, Some(_), None) => unreachable!("handled by the arm above"),
        };
        let why = format!(
            "the cluster of model vertex {} could not be voxelized on its own ({e}): merged with the nearest, of model vertex {}",
            cluster.vertices[0], other.vertices[0]
        );
        let joined = cluster.joined(&other, model);
        let mut merged = merged;
        merged.extend(other_merged);
        merged.push(why);
        todo.push_front((joined, merged));
    }
    done.sort_by_key(|g| g.cluster.vertices[0]);
    Ok(done)
}

/// The groups with each set of `sets` (indices into `groups`, each with why) merged into one
/// cluster and voxelized again.
fn regroup(
    model: &Mesh,
    groups: Vec<Arc<ClusterGrid>>,
    sets: Vec<(Vec<usize>, String)>,
    params: &ClusterVoxels,
) -> Result<Vec<Arc<ClusterGrid>>, Error> {
    let mut taken = vec![false; groups.len()];
    let mut todo = Vec::new();
    for (set, why) in sets {
        let mut merged = Vec::new();
        let mut cluster: Option<Cluster> = None;
        for &k in &set {
            taken[k] = true;
            merged.extend(groups[k].merged.iter().cloned());
            cluster = Some(match cluster {
                None => groups[k].cluster.clone(),
                Some(c) => c.joined(&groups[k].cluster, model),
            });
        }
        merged.push(why);
        todo.push((cluster.expect("a set has members"), merged));
    }
    let done = groups
        .into_iter()
        .zip(taken)
        .filter(|(_, t)| !t)
        .map(|(g, _)| g)
        .collect();
    voxelize(model, done, todo, params)
}

/// The index of the group nearest to group `k` (by bounding spheres; ties to the smaller
/// index).
fn nearest(groups: &[Arc<ClusterGrid>], k: usize) -> usize {
    (0..groups.len())
        .filter(|&j| j != k)
        .min_by(|&a, &b| {
            let gap = |j: usize| groups[k].cluster.gap_to(&groups[j].cluster);
            gap(a).total_cmp(&gap(b)).then(a.cmp(&b))
        })
        .expect("at least two groups")
}

/// What a cluster's cage depends on beside its grid: its part of the refinement and of the
/// vertex budget.
#[derive(Debug, Clone, PartialEq)]
struct Share {
    refine: RefineParams,
    max_vertices: Option<u32>,
    min_vertices: Option<u32>,
}

/// The cage of a model on several grids (see [`super::Voxelized::cage`]): `groups` are the
/// clusters' grids, `parts` the model's part count, `voxelized` the voxelization's time.
pub(super) fn cage(
    model: &Mesh,
    mut groups: Vec<Arc<ClusterGrid>>,
    voxels: &ClusterVoxels,
    params: &CageParams,
    parts: usize,
    voxelized: f64,
    start: Instant,
) -> Result<Cage, Error> {
    // Trees and cages already made, by grid: a merge leaves the other clusters' as they were.
    let mut trees: Vec<(Arc<ClusterGrid>, ObbTree, f64)> = Vec::new();
    let mut cages: Vec<(Arc<ClusterGrid>, Share, Result<Cage, Error>)> = Vec::new();
    loop {
        if groups.len() == 1 {
            // Merged down to one grid: the whole model, as on one grid from the start.
            let g = &groups[0];
            let cage = g.grid.cage(&g.mesh, params, voxelized, start);
            return with_parts_info(cage, model, parts, params.voxel.parts, g.merged.clone());
        }
        // 2.2, 2.3: every cluster's tree (a cluster without one goes with the nearest).
        let mut failed = None;
        for (k, g) in groups.iter().enumerate() {
            if trees.iter().any(|(t, _, _)| Arc::ptr_eq(t, g)) {
                continue;
            }
            let mut seconds = 0.0;
            match timed(&mut seconds, || g.grid.tree(params)) {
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
            let result = cluster_cage(g, tree, seconds, &shares[k], params);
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
            let cage = result.expect("every cage passed");
            done.push((g.clone(), base[k].nodes.len(), share, cage));
        }
        return join(model, done, params, parts, start, voxelized);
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
) -> Result<Cage, Error> {
    let start = Instant::now();
    let mut p = params.clone();
    p.refine = share.refine.clone();
    p.improve.max_vertices = share.max_vertices;
    p.improve.min_vertices = share.min_vertices;
    let seconds = g.grid.seconds();
    let mut timings = g.grid.timings(seconds);
    timings.tree = tree_seconds;
    let (tree, refinement) = if p.refine.is_empty() {
        (tree.clone(), None)
    } else {
        let (tree, r) = timed(&mut timings.refine, || g.grid.refine(tree, &p.refine, &p))?;
        (tree, Some(r))
    };
    g.grid
        .finish(&g.mesh, tree, refinement, timings, seconds, start, &p)
}

/// Each cluster's part of `params.refine` (leaf ids of the joined tree, see
/// [`super::Voxelized::cage`], and the region) and of the vertex budget (in proportion to its
/// leaf boxes, at least 4). An id that is no leaf, or a region without a leaf, is an input
/// error that lists the joined tree's leaves.
fn shares(params: &CageParams, trees: &[&ObbTree]) -> Result<Vec<Share>, Error> {
    let refine = &params.refine;
    let mut local: Vec<RefineParams> = trees
        .iter()
        .map(|_| RefineParams {
            depth: refine.depth,
            ..RefineParams::default()
        })
        .collect();
    if !refine.is_empty() {
        refine.validate()?;
        let mut offsets = Vec::with_capacity(trees.len());
        let mut next = 0;
        for t in trees {
            offsets.push(next);
            next += t.nodes.len();
        }
        let leaves: Vec<usize> = trees
            .iter()
            .zip(&offsets)
            .flat_map(|(t, &o)| t.leaves.iter().map(move |&l| o + l))
            .collect();
        for &id in &refine.leaves {
            let k = offsets.iter().rposition(|&o| o <= id).expect("offset 0");
            let local_id = id - offsets[k];
            if !trees[k].leaves.contains(&local_id) {
                return Err(TreeError::UnknownLeaf { id, leaves }.into());
            }
            local[k].leaves.push(local_id);
        }
        if let Some([lo, hi]) = refine.region {
            let mut any = false;
            for (k, t) in trees.iter().enumerate() {
                if !t.leaves_in_region(lo, hi).is_empty() {
                    local[k].region = Some([lo, hi]);
                    any = true;
                }
            }
            if !any {
                return Err(TreeError::NoLeafInRegion { lo, hi, leaves }.into());
            }
        }
    }
    let weights: Vec<usize> = trees.iter().map(|t| t.leaves.len()).collect();
    let max = split(params.improve.max_vertices, &weights);
    let min = split(params.improve.min_vertices, &weights);
    Ok((0..trees.len())
        .map(|k| Share {
            refine: local[k].clone(),
            max_vertices: max[k],
            min_vertices: match (min[k], max[k]) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, _) => a,
            },
        })
        .collect())
}

/// `total` split in proportion to `weights` (largest remainders, ties to the first), each share
/// at least 4, the fewest vertices of a closed cage.
fn split(total: Option<u32>, weights: &[usize]) -> Vec<Option<u32>> {
    let Some(total) = total else {
        return vec![None; weights.len()];
    };
    let sum: usize = weights.iter().sum::<usize>().max(1);
    let exact: Vec<f64> = weights
        .iter()
        .map(|&w| total as f64 * w as f64 / sum as f64)
        .collect();
    let mut shares: Vec<u32> = exact.iter().map(|x| x.floor() as u32).collect();
    let mut order: Vec<usize> = (0..weights.len()).collect();
    order.sort_by(|&a, &b| {
        let frac = |k: usize| exact[k] - exact[k].floor();
        frac(b).total_cmp(&frac(a)).then(a.cmp(&b))
    });
    let left = total.saturating_sub(shares.iter().sum());
    for &k in order.iter().take(left as usize) {
        shares[k] += 1;
    }
    shares.into_iter().map(|s| Some(s.max(4))).collect()
}

/// The bounding box of `mesh`, grown by `margin` on every side: `[lo, hi]`.
fn bounds(mesh: &Mesh, margin: f64) -> [[f64; 3]; 2] {
    let mut b = [[f64::INFINITY; 3], [f64::NEG_INFINITY; 3]];
    for p in mesh.positions() {
        for k in 0..3 {
            b[0][k] = b[0][k].min(p[k] - margin);
            b[1][k] = b[1][k].max(p[k] + margin);
        }
    }
    b
}

/// The sets of boxes that meet (touching included), chained; each set ascending, the sets by
/// their first member. Empty when no two boxes meet.
fn meeting(boxes: &[[[f64; 3]; 2]]) -> Vec<Vec<usize>> {
    let mut order: Vec<usize> = (0..boxes.len()).collect();
    order.sort_by(|&a, &b| boxes[a][0][0].total_cmp(&boxes[b][0][0]).then(a.cmp(&b)));
    let mut parent: Vec<usize> = (0..boxes.len()).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    let mut any = false;
    for (n, &a) in order.iter().enumerate() {
        for &b in &order[n + 1..] {
            if boxes[b][0][0] > boxes[a][1][0] {
                break;
            }
            if (0..3).all(|k| boxes[a][0][k] <= boxes[b][1][k] && boxes[b][0][k] <= boxes[a][1][k])
            {
                let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
                parent[ra.max(rb)] = ra.min(rb);
                any = true;
            }
        }
    }
    if !any {
        return Vec::new();
    }
    let mut sets: Vec<Vec<usize>> = vec![Vec::new(); boxes.len()];
    for k in 0..boxes.len() {
        let r = find(&mut parent, k);
        sets[r].push(k);
    }
    sets.into_iter().filter(|s| s.len() > 1).collect()
}

/// Where a cluster's tree nodes and cage elements sit in the joined cage.
pub(super) struct Offsets {
    /// Tree id of the cluster's first node.
    pub(super) node: usize,
    /// The cluster's nodes before any refinement.
    pub(super) base_nodes: usize,
    /// The cluster's first cage vertex.
    pub(super) cage_vertex: usize,
    /// The cluster's first cage triangle.
    pub(super) cage_triangle: usize,
}

/// The nodes `tree` had before `refinement` added its own (all of them without one).
pub(super) fn nodes_before_refinement(tree: &ObbTree, refinement: Option<&Refinement>) -> usize {
    refinement
        .into_iter()
        .flat_map(|r| &r.refined)
        .flat_map(|l| tree.nodes[l.id].children.iter().copied())
        .min()
        .unwrap_or(tree.nodes.len())
}

/// The report entry of one cluster's cage (`cluster` is the cluster's own mesh).
pub(super) fn cluster_info(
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
pub(super) fn with_parts_info(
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

/// The clusters' cages (each with its grid, its node count before refinement and its share)
/// joined into one cage of the whole model, verified and measured as one.
fn join(
    model: &Mesh,
    done: Vec<(Arc<ClusterGrid>, usize, Share, Cage)>,
    params: &CageParams,
    parts: usize,
    start: Instant,
    voxelized: f64,
) -> Result<Cage, Error> {
    let base_total: usize = done.iter().map(|d| d.1).sum();
    // Tree ids: every cluster's nodes before refinement in turn, then the refinements' nodes.
    let mut node_at = Vec::with_capacity(done.len());
    let (mut base_next, mut new_next) = (0, base_total);
    for (_, base, _, cage) in &done {
        node_at.push((base_next, new_next));
        base_next += base;
        new_next += cage.tree.nodes.len() - base;
    }
    let global = |k: usize, id: usize| {
        let (b, n) = node_at[k];
        if id < done[k].1 {
            b + id
        } else {
            n + id - done[k].1
        }
    };
    let mut nodes: Vec<Option<TreeNode>> = vec![None; new_next];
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
    for (k, (g, base, share, cage)) in done.iter().enumerate() {
        let map = |id: usize| global(k, id);
        for n in &cage.tree.nodes {
            let mut n = n.clone();
            n.id = map(n.id);
            n.parent = n.parent.map(map);
            n.children = n.children.iter().map(|&c| map(c)).collect();
            let id = n.id;
            nodes[id] = Some(n);
        }
        tree.leaves.extend(cage.tree.leaves.iter().map(|&l| map(l)));
        tree.boxes.extend(cage.tree.boxes.iter().cloned());
        let vertices = &g.cluster.vertices;
        tree.leaf_vertices.extend(
            cage.tree
                .leaf_vertices
                .iter()
                .map(|vs| vs.iter().map(|&v| vertices[v as usize]).collect()),
        );
        let at = Offsets {
            node: node_at[k].0,
            base_nodes: *base,
            cage_vertex: positions.len(),
            cage_triangle: triangles.len(),
        };
        let solid_base = solids.len() as u32;
        let vertex_base = positions.len() as u32;
        positions.extend_from_slice(cage.mesh.positions());
        triangles.extend(
            cage.mesh
                .triangles()
                .iter()
                .map(|t| t.map(|v| v + vertex_base)),
        );
        solids.extend(cage.solids.iter().map(|s| Solid {
            shape: s.shape.clone(),
            leaves: s.leaves.iter().map(|&l| map(l)).collect(),
            fills: s.fills.iter().map(|&l| map(l)).collect(),
        }));
        let p = &cage.provenance;
        provenance.vertex_solids.extend(
            p.vertex_solids
                .iter()
                .map(|s| s.iter().map(|&i| i + solid_base).collect()),
        );
        provenance
            .nearest_solid
            .extend(p.nearest_solid.iter().map(|&i| i + solid_base));
        provenance
            .face_solid
            .extend(p.face_solid.iter().map(|f| f.map(|i| i + solid_base)));
        add_timings(&mut timings, &cage.timings);
        let base_leaves = cage
            .info
            .refinement
            .as_ref()
            .map_or(cage.tree.leaves.len(), |r| r.leaves_before);
        leaves_before += base_leaves;
        leaves_after += cage.tree.leaves.len();
        if let Some(r) = &cage.info.refinement {
            let joined = refinement.get_or_insert_with(|| Refinement {
                depth: r.depth,
                leaves_before: 0,
                leaves_after: 0,
                refined: Vec::new(),
                refused: Vec::new(),
            });
            joined.refined.extend(r.refined.iter().map(|l| RefinedLeaf {
                id: map(l.id),
                leaves: l.leaves.iter().map(|&i| map(i)).collect(),
            }));
            joined.refused.extend(r.refused.iter().map(|l| RefusedLeaf {
                id: map(l.id),
                guard: l.guard,
            }));
        }
        clusters.push(cluster_info(
            cage,
            &g.mesh,
            g.cluster.parts.len(),
            &at,
            g.merged.clone(),
            share.max_vertices,
            share.min_vertices,
        ));
    }
    if let Some(r) = &mut refinement {
        r.leaves_before = leaves_before;
        r.leaves_after = leaves_after;
        r.refined.sort_by_key(|l| l.id);
        r.refused.sort_by_key(|l| l.id);
    }
    tree.nodes = nodes
        .into_iter()
        .map(|n| n.expect("every id is a node of one cluster"))
        .collect();
    let mesh = Mesh::new(positions, triangles).expect("the clusters' cages are valid meshes");
    // The joined cage, checked as one against the whole model, and measured on its scale.
    let t = &mut timings;
    let verification = timed(&mut t.verify, || {
        verify::verify_with(&mesh, model, &params.verify)
    })?;
    let diagonal = voxel::initial_box(model).map_or_else(
        |_| {
            done.iter()
                .map(|d| d.3.info.initial_box_diagonal)
                .fold(0.0, f64::max)
        },
        |b| b.diagonal(),
    );
    let metrics = timed(&mut t.verify, || {
        metrics::measure(
            &mesh,
            model,
            tree.leaves.len(),
            &verification.vertex_distances,
            diagonal,
            params.verify.hausdorff,
        )
    });
    timings.voxelize = done.iter().map(|d| d.0.grid.seconds()).sum();
    timings.total = voxelized + start.elapsed().as_secs_f64();
    let info = joined_info(
        &done,
        tree.nodes.len(),
        refinement,
        diagonal,
        PartsInfo {
            parts,
            rule: params.voxel.parts,
            clusters,
        },
    );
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

/// Adds each stage's time of `b` to `a`'s (not the voxelization and the total, which the
/// join counts itself).
fn add_timings(a: &mut Timings, b: &Timings) {
    a.tree += b.tree;
    a.refine += b.refine;
    a.merge += b.merge;
    a.handles += b.handles;
    a.union += b.union;
    a.improve += b.improve;
    a.verify += b.verify;
}

/// The run facts of the joined cage: counts summed over the clusters, the finest cluster's grid.
fn joined_info(
    done: &[(Arc<ClusterGrid>, usize, Share, Cage)],
    tree_nodes: usize,
    refinement: Option<Refinement>,
    diagonal: f64,
    parts: PartsInfo,
) -> RunInfo {
    let infos: Vec<&RunInfo> = done.iter().map(|d| &d.3.info).collect();
    let finest = infos
        .iter()
        .min_by(|a, b| a.voxel_size.total_cmp(&b.voxel_size))
        .expect("at least two clusters");
    let sum = |f: fn(&RunInfo) -> usize| infos.iter().map(|i| f(i)).sum::<usize>();
    let mut guards_fired: Vec<(crate::stages::tree::Guard, usize)> = Vec::new();
    for i in &infos {
        for &(guard, n) in &i.guards_fired {
            match guards_fired.iter_mut().find(|(g, _)| *g == guard) {
                Some((_, m)) => *m += n,
                None => guards_fired.push((guard, n)),
            }
        }
    }
    let holes = infos.iter().fold(Holes::default(), |h, i| Holes {
        boundary_edges: h.boundary_edges + i.holes.boundary_edges,
        boundary_loops: h.boundary_loops + i.holes.boundary_loops,
        filled: h.filled || i.holes.filled,
        filled_triangles: h.filled_triangles + i.holes.filled_triangles,
        filled_cells: h.filled_cells + i.holes.filled_cells,
    });
    let handles = infos
        .iter()
        .fold(HandleReport::default(), |h, i| HandleReport {
            boxes_genus: h.boxes_genus + i.handles.boxes_genus,
            allowed_genus: h.allowed_genus + i.handles.allowed_genus,
            fillers: h.fillers + i.handles.fillers,
            boxes_genus_after: h.boxes_genus_after + i.handles.boxes_genus_after,
        });
    let merge = infos.iter().fold(MergeReport::default(), |m, i| {
        let r = &i.merge;
        MergeReport {
            adjacent_pairs: m.adjacent_pairs + r.adjacent_pairs,
            tried: m.tried + r.tried,
            kept: m.kept + r.kept,
            rejected_twisted: m.rejected_twisted + r.rejected_twisted,
            rejected_uncovered: m.rejected_uncovered + r.rejected_uncovered,
            rejected_overlap: m.rejected_overlap + r.rejected_overlap,
            rejected_model: m.rejected_model + r.rejected_model,
            rejected_other_obbs: m.rejected_other_obbs + r.rejected_other_obbs,
            skipped_taken: m.skipped_taken + r.skipped_taken,
        }
    });
    let improve = infos
        .iter()
        .map(|i| i.improve.as_ref())
        .collect::<Option<Vec<&ImproveReport>>>()
        .map(|reports| {
            let quality = |q: Vec<&Quality>| Quality {
                vertices: q.iter().map(|q| q.vertices).sum(),
                caps: q.iter().map(|q| q.caps).sum(),
                needles: q.iter().map(|q| q.needles).sum(),
                high_valence: q.iter().map(|q| q.high_valence).sum(),
                max_valence: q.iter().map(|q| q.max_valence).max().unwrap_or(0),
                min_angle_deg: q
                    .iter()
                    .map(|q| q.min_angle_deg)
                    .fold(f64::INFINITY, f64::min),
            };
            let count = |f: fn(&ImproveReport) -> usize| reports.iter().map(|r| f(r)).sum();
            ImproveReport {
                before: quality(reports.iter().map(|r| &r.before).collect()),
                after: quality(reports.iter().map(|r| &r.after).collect()),
                splits: count(|r| r.splits),
                collapses: count(|r| r.collapses),
                flips: count(|r| r.flips),
                moves: count(|r| r.moves),
                refused_splits: count(|r| r.refused_splits),
                refused_collapses: count(|r| r.refused_collapses),
                refused_flips: count(|r| r.refused_flips),
                refused_moves: count(|r| r.refused_moves),
                later_rounds_kept: count(|r| r.later_rounds_kept),
                later_rounds_rerun: count(|r| r.later_rounds_rerun),
                shrink: reports.iter().any(|r| r.shrink),
                kept: reports
                    .iter()
                    .flat_map(|r| r.kept.iter().copied())
                    .collect(),
            }
        });
    RunInfo {
        voxel_size: finest.voxel_size,
        voxel_size_coarsened_from: finest.voxel_size_coarsened_from,
        grid: finest.grid,
        feature_voxels: sum(|i| i.feature_voxels),
        inner_voxels: sum(|i| i.inner_voxels),
        holes,
        tree_nodes,
        guards_fired,
        refinement,
        merge,
        handles,
        improve,
        solid_parts: sum(|i| i.solid_parts),
        voids_dropped: sum(|i| i.voids_dropped),
        repairs: sum(|i| i.repairs),
        merged_solids: sum(|i| i.merged_solids),
        initial_box_diagonal: diagonal,
        parts: Some(parts),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_budget_is_split_by_weight_with_at_least_four_each() {
        assert_eq!(split(Some(100), &[1, 1, 2]), [Some(25), Some(25), Some(50)]);
        assert_eq!(split(Some(10), &[1, 1, 1]), [Some(4), Some(4), Some(4)]);
        assert_eq!(split(Some(31), &[1, 1]), [Some(16), Some(15)]);
        assert_eq!(split(None, &[1, 1]), [None, None]);
    }

    #[test]
    fn meeting_boxes_are_chained_into_sets() {
        let b = |x: f64| [[x, 0.0, 0.0], [x + 1.0, 1.0, 1.0]];
        // 0 and 1 touch, 1 and 2 overlap, 3 stands apart, 4 overlaps 3 in x only.
        let mut far = b(10.0);
        far[0][1] = 5.0;
        far[1][1] = 6.0;
        let boxes = [b(0.0), b(1.0), b(1.5), b(10.0), far];
        assert_eq!(meeting(&boxes), [vec![0, 1, 2]]);
        assert!(meeting(&[b(0.0), b(3.0)]).is_empty());
    }
}
