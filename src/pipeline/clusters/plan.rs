//! The plan of the clusters' runs: how each cluster is voxelized (and merged with the nearest
//! when it cannot be alone), its share of the refinement and of the vertex budget, and which
//! clusters' cages meet and must be run as one.

use crate::error::Error;
use crate::mesh::Mesh;
use crate::pipeline::voxelized::{ClusterGrid, Grid};
use crate::pipeline::CageParams;
use crate::stages::tree::{ObbTree, RefineParams, TreeError};
use crate::stages::voxel::parts::{voxel_floor, Cluster};
use crate::stages::voxel::{self, VoxelError, VoxelParams, VoxelSize};
use std::collections::VecDeque;
use std::sync::Arc;

/// How the clusters are voxelized: the voxel parameters, and the floor on the voxel edge that
/// keeps their grids within the cell budget ([`Parts::Clusters`]), set once from the clusters
/// as found and kept for any merged later.
#[derive(Debug, Clone)]
pub(crate) struct ClusterVoxels {
    params: VoxelParams,
    floor: Option<f64>,
}

impl ClusterVoxels {
    /// The floor for the clusters of `todo`, under `params`.
    pub(crate) fn new(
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
/// of `done`; a cluster that cannot be voxelized on its own (on one line, too few points), or
/// is flat while another cluster is left, is merged with the nearest other cluster and
/// voxelized again (a flat model alone gets a slab, [`voxel::initial_box_or_slab`]). Returns every grid, ordered by the
/// smallest vertex of its cluster. Other voxelization errors, and one of the last cluster
/// left, are returned as they are.
pub(crate) fn voxelize(
    model: &Mesh,
    mut done: Vec<Arc<ClusterGrid>>,
    todo: Vec<(Cluster, Vec<String>)>,
    params: &ClusterVoxels,
) -> Result<Vec<Arc<ClusterGrid>>, Error> {
    let mut todo: VecDeque<(Cluster, Vec<String>)> = todo.into();
    while let Some((cluster, merged)) = todo.pop_front() {
        let mesh = cluster.mesh(model);
        // A flat cluster joins the nearest other; a flat model alone gets a slab.
        let flat = match voxel::initial_box(&mesh) {
            Err(e @ VoxelError::Flat { .. }) if !(done.is_empty() && todo.is_empty()) => Some(e),
            _ => None,
        };
        let e = match flat.map_or_else(|| Grid::new(&mesh, &params.of(&mesh), 1), |e| Err(e.into()))
        {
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
                    | VoxelError::Collinear { .. }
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
pub(super) fn regroup(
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
pub(super) fn nearest(groups: &[Arc<ClusterGrid>], k: usize) -> usize {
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
pub(super) struct Share {
    pub(super) refine: RefineParams,
    pub(super) max_vertices: Option<u32>,
    pub(super) min_vertices: Option<u32>,
}

/// Each cluster's part of `params.refine` (leaf ids of the joined tree, see
/// [`crate::pipeline::Voxelized::cage`], and the region) and of the vertex budget (in proportion to its
/// leaf boxes, at least 4). An id that is no leaf, or a region without a leaf, is an input
/// error that lists the joined tree's leaves.
pub(super) fn shares(params: &CageParams, trees: &[&ObbTree]) -> Result<Vec<Share>, Error> {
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
pub(super) fn bounds(mesh: &Mesh, margin: f64) -> [[f64; 3]; 2] {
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
pub(super) fn meeting(boxes: &[[[f64; 3]; 2]]) -> Vec<Vec<usize>> {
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
