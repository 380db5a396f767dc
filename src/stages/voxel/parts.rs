//! The model's connected parts, and the clusters of parts that get one voxel grid each (ours;
//! the paper lays one grid over the whole model, 2.1).
//!
//! One grid spends its resolution on the empty space between parts that lie far apart: two
//! unit spheres 600 units apart get 48 cells over 602 units, a fraction of a cell each, and so
//! one box around both. Clustering the parts first gives each cluster a grid of its own, with
//! the resolution over its own size, and so a cage that follows it.
//!
//! A part is a connected component of the welded model's triangles (triangles sharing a vertex
//! are connected). Each part has a bounding sphere: the centroid of its vertices and the
//! largest distance from it, both unchanged by a rigid motion (paper 3.4). Two parts are
//! *near* when the gap between their spheres is at most `gap` of [`Parts::Clusters`] times the
//! larger sphere's diameter; a cluster is a set of parts joined by chains of near pairs (single
//! linkage). Parts that touch or overlap, such as a character's separate eyes and teeth, are
//! always near.
//!
//! A vertex no triangle uses goes with the cluster whose sphere is nearest to it; a point cloud
//! (no triangles at all) is one cluster.

use super::{VoxelError, VoxelParams, VoxelSize};
use crate::mesh::Mesh;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// How the model's parts are voxelized (ours; the paper lays one grid over the whole model).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(rename_all = "snake_case")]
pub enum Parts {
    /// One grid over the whole model, whatever its parts (the paper, 2.1).
    OneGrid,
    /// One grid per cluster of parts, each run through the whole pipeline and the cages
    /// joined: parts whose bounding spheres lie within `gap` times the larger one's diameter of
    /// each other are one cluster (see the [module](self)). Range `gap` >= 0, finite.
    Clusters {
        /// The largest gap between two bounding spheres, as a multiple of the larger one's
        /// diameter, that keeps two parts in one cluster. [`DEFAULT_GAP`] by default.
        gap: f64,
        /// With [`VoxelSize::Resolution`]`(n)`, the clusters' grids together hold at most
        /// about `budget * n^3` cells: over it, every cluster's voxel edge is raised to a
        /// common floor, the smallest that fits (so small clusters get fewer cells, large ones
        /// keep their own), never above the edge one grid over the whole model would have.
        /// [`DEFAULT_BUDGET`] by default; range (0, inf). Other voxel sizes are never changed.
        budget: f64,
    },
}

/// The default `budget` of [`Parts::Clusters`], 8 (ours): up to seven compact clusters each
/// keep the resolution they would have alone, and a model of 100 equal small parts, 17 cells
/// across each instead of 48, is caged in under a second (docs/inputs.md, "Parts far apart"); each
/// cluster's tree costs time in proportion to its cells.
pub const DEFAULT_BUDGET: f64 = 8.0;

impl Parts {
    /// Checks `gap` (finite, >= 0) and `budget` (finite, > 0).
    pub fn validate(&self) -> Result<(), VoxelError> {
        match *self {
            Parts::Clusters { gap, .. } if !(gap.is_finite() && gap >= 0.0) => {
                Err(VoxelError::BadGap(gap))
            }
            Parts::Clusters { budget, .. } if !(budget.is_finite() && budget > 0.0) => {
                Err(VoxelError::BadBudget(budget))
            }
            _ => Ok(()),
        }
    }
}

/// The voxel edge floor that keeps the grids of `clusters` (each a mesh of its own) within
/// `params.parts`' budget (see [`Parts::Clusters`]), or `None` when they fit at their own
/// edges (or the voxel size is not a resolution). `whole` is the edge one grid over the whole
/// model would have: the floor is never above it.
pub(crate) fn voxel_floor(clusters: &[Mesh], params: &VoxelParams, whole: f64) -> Option<f64> {
    let (VoxelSize::Resolution(n), Parts::Clusters { budget, .. }) = (params.size, params.parts)
    else {
        return None;
    };
    // Each cluster's initial box extents and own edge; a cluster without a box (flat) is left
    // to the voxelization to refuse.
    let boxes: Vec<([f64; 3], f64)> = clusters
        .iter()
        .filter_map(|m| super::initial_box(m).ok())
        .map(|b| {
            let extents = [0, 1, 2].map(|k| b.hi[k] - b.lo[k]);
            let longest = 2.0 * b.half_extents().iter().cloned().fold(0.0, f64::max);
            (extents, longest / n as f64)
        })
        .collect();
    let cap = budget * (n as f64).powi(3);
    let cells = |floor: f64| -> f64 {
        boxes
            .iter()
            .map(|(e, own)| {
                let size = own.max(floor);
                e.iter()
                    .map(|x| (x / size).ceil().max(1.0) + 2.0)
                    .product::<f64>()
            })
            .sum()
    };
    let lowest = boxes.iter().map(|b| b.1).fold(f64::INFINITY, f64::min);
    if boxes.is_empty() || cells(lowest) <= cap {
        return None;
    }
    if cells(whole) > cap {
        return Some(whole);
    }
    // The cell count only falls as the floor rises: bisect between the finest own edge (over
    // the cap) and the whole model's (under it).
    let (mut lo, mut hi) = (lowest, whole);
    for _ in 0..64 {
        let mid = 0.5 * (lo + hi);
        if cells(mid) <= cap {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

/// The default `gap` of [`Parts::Clusters`]: parts closer than the larger one's size stay one
/// cluster (ours). Two equal parts that far apart still get a third of the resolution each
/// that they would get alone, and one grid still gives them a cage each: two unit spheres
/// 1 diameter apart get a volume ratio of 2.06 on one grid, against 1.94 on a grid each
/// (docs/inputs.md, "Parts far apart"). Beyond it each gets a grid of its own; the boxes of the
/// catalogue's multi-part models (octopus, teapot) all overlap, so they stay one cluster.
pub const DEFAULT_GAP: f64 = 1.0;

impl Default for Parts {
    fn default() -> Self {
        Parts::Clusters {
            gap: DEFAULT_GAP,
            budget: DEFAULT_BUDGET,
        }
    }
}

/// A connected part of the model, with its bounding sphere.
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    /// The smallest vertex index of the part (its name, as [`Mesh::vertex_components`] gives).
    pub root: u32,
    /// Triangles of the part.
    pub triangles: usize,
    /// The centroid of the part's vertices, in model units.
    pub centre: DVec3,
    /// The largest distance of a vertex of the part from `centre`, in model units.
    pub radius: f64,
}

/// A cluster of parts: what one voxel grid covers.
#[derive(Debug, Clone, PartialEq)]
pub struct Cluster {
    /// The parts, by [`Part::root`], ascending.
    pub parts: Vec<u32>,
    /// The model's vertices that belong to the cluster, ascending.
    pub vertices: Vec<u32>,
    /// The model's triangles that belong to the cluster, ascending.
    pub triangles: Vec<u32>,
    /// The centroid of the cluster's vertices, in model units.
    pub centre: DVec3,
    /// The largest distance of a vertex of the cluster from `centre`, in model units.
    pub radius: f64,
}

/// The bounding sphere of some vertices of `mesh`: their centroid and largest distance.
fn sphere(mesh: &Mesh, vertices: impl Iterator<Item = u32> + Clone) -> (DVec3, f64) {
    let p = |v: u32| DVec3::from_array(mesh.positions()[v as usize]);
    let (sum, n) = vertices
        .clone()
        .fold((DVec3::ZERO, 0usize), |(s, n), v| (s + p(v), n + 1));
    let centre = sum / n.max(1) as f64;
    let radius = vertices.map(|v| p(v).distance(centre)).fold(0.0, f64::max);
    (centre, radius)
}

/// The gap between two bounding spheres, in model units (negative where they overlap).
fn gap_between(a: (DVec3, f64), b: (DVec3, f64)) -> f64 {
    a.0.distance(b.0) - a.1 - b.1
}

/// The model's connected parts (components of its triangles), by root, ascending; empty for a
/// point cloud. Vertices no triangle uses belong to no part.
pub fn parts(mesh: &Mesh) -> Vec<Part> {
    let roots = mesh.vertex_components();
    let mut members: std::collections::BTreeMap<u32, (Vec<u32>, usize)> = Default::default();
    for t in mesh.triangles() {
        members.entry(roots[t[0] as usize]).or_default().1 += 1;
    }
    let mut used = vec![false; roots.len()];
    for t in mesh.triangles() {
        for &v in t {
            used[v as usize] = true;
        }
    }
    for (v, &root) in roots.iter().enumerate() {
        if used[v] {
            members
                .get_mut(&root)
                .expect("a used vertex's part has a triangle")
                .0
                .push(v as u32);
        }
    }
    members
        .into_iter()
        .map(|(root, (vertices, triangles))| {
            let (centre, radius) = sphere(mesh, vertices.iter().copied());
            Part {
                root,
                triangles,
                centre,
                radius,
            }
        })
        .collect()
}

/// Finds `x`'s set in a union-find forest, halving the path.
fn find(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

/// The clusters of `mesh`'s parts under the rule `gap` (see the [module](self)), ordered by
/// their smallest vertex. A mesh of one part, and a point cloud, is one cluster of every
/// vertex and triangle.
pub fn clusters(mesh: &Mesh, gap: f64) -> Vec<Cluster> {
    let parts = parts(mesh);
    if parts.len() <= 1 {
        return vec![whole(mesh, &parts)];
    }
    // Near pairs by a sweep along x: near parts have overlapping x-intervals once each sphere
    // is grown to (1 + 2 gap) times its radius.
    let grow = 1.0 + 2.0 * gap;
    let mut order: Vec<usize> = (0..parts.len()).collect();
    let lo = |i: usize| parts[i].centre.x - grow * parts[i].radius;
    let hi = |i: usize| parts[i].centre.x + grow * parts[i].radius;
    order.sort_by(|&a, &b| lo(a).total_cmp(&lo(b)).then(a.cmp(&b)));
    let mut parent: Vec<usize> = (0..parts.len()).collect();
    for (k, &i) in order.iter().enumerate() {
        for &j in &order[k + 1..] {
            if lo(j) > hi(i) {
                break;
            }
            let (a, b) = (&parts[i], &parts[j]);
            let limit = gap * 2.0 * a.radius.max(b.radius);
            if gap_between((a.centre, a.radius), (b.centre, b.radius)) <= limit {
                let (ri, rj) = (find(&mut parent, i), find(&mut parent, j));
                parent[ri.max(rj)] = ri.min(rj);
            }
        }
    }
    let set_of: Vec<usize> = (0..parts.len()).map(|i| find(&mut parent, i)).collect();
    if set_of.iter().all(|&s| s == 0) {
        return vec![whole(mesh, &parts)];
    }
    // Parts are in root order, so the set of part i is named by its first (smallest) part, and
    // the sets come in the order of their smallest vertex.
    let mut sets: Vec<usize> = set_of.clone();
    sets.sort_unstable();
    sets.dedup();
    let slot_of_set = |s: usize| sets.binary_search(&s).expect("a set");
    let roots = mesh.vertex_components();
    let part_of_root = |r: u32| parts.binary_search_by_key(&r, |p| p.root).ok();
    let mut vertex_slot: Vec<Option<usize>> = roots
        .iter()
        .map(|&r| part_of_root(r).map(|i| slot_of_set(set_of[i])))
        .collect();
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); sets.len()];
    for (i, p) in parts.iter().enumerate() {
        members[slot_of_set(set_of[i])].push(p.root);
    }
    let mut out: Vec<Cluster> = members
        .into_iter()
        .enumerate()
        .map(|(slot, parts)| {
            let vertices: Vec<u32> = (0..roots.len() as u32)
                .filter(|&v| vertex_slot[v as usize] == Some(slot))
                .collect();
            let (centre, radius) = sphere(mesh, vertices.iter().copied());
            Cluster {
                parts,
                vertices,
                triangles: Vec::new(),
                centre,
                radius,
            }
        })
        .collect();
    // A vertex no triangle uses goes with the nearest cluster.
    for (v, slot) in vertex_slot.iter_mut().enumerate() {
        if slot.is_none() {
            let p = DVec3::from_array(mesh.positions()[v]);
            let nearest = (0..out.len())
                .min_by(|&a, &b| {
                    let d = |c: &Cluster| p.distance(c.centre) - c.radius;
                    d(&out[a]).total_cmp(&d(&out[b])).then(a.cmp(&b))
                })
                .expect("at least two clusters");
            *slot = Some(nearest);
            out[nearest].vertices.push(v as u32);
        }
    }
    for (t, tri) in mesh.triangles().iter().enumerate() {
        let slot = vertex_slot[tri[0] as usize].expect("every vertex has a cluster");
        out[slot].triangles.push(t as u32);
    }
    for c in &mut out {
        c.vertices.sort_unstable();
    }
    out
}

/// The whole model, of these `parts`, as one cluster.
fn whole(mesh: &Mesh, parts: &[Part]) -> Cluster {
    let n = mesh.positions().len() as u32;
    let (centre, radius) = sphere(mesh, 0..n);
    Cluster {
        parts: parts.iter().map(|p| p.root).collect(),
        vertices: (0..n).collect(),
        triangles: (0..mesh.triangles().len() as u32).collect(),
        centre,
        radius,
    }
}

impl Cluster {
    /// The cluster as a mesh of its own: its vertices in model order, renumbered from 0, and its
    /// triangles in model order. The whole model gives the model itself.
    pub fn mesh(&self, model: &Mesh) -> Mesh {
        let mut local = vec![u32::MAX; model.positions().len()];
        for (i, &v) in self.vertices.iter().enumerate() {
            local[v as usize] = i as u32;
        }
        let positions = self
            .vertices
            .iter()
            .map(|&v| model.positions()[v as usize])
            .collect();
        let triangles = self
            .triangles
            .iter()
            .map(|&t| model.triangles()[t as usize].map(|v| local[v as usize]))
            .collect();
        Mesh::new(positions, triangles).expect("a part of a valid mesh is valid")
    }

    /// This cluster and `other` as one, ordered as [`clusters`] orders them.
    pub fn joined(&self, other: &Cluster, model: &Mesh) -> Cluster {
        let merge = |a: &[u32], b: &[u32]| {
            let mut v: Vec<u32> = a.iter().chain(b).copied().collect();
            v.sort_unstable();
            v.dedup();
            v
        };
        let vertices = merge(&self.vertices, &other.vertices);
        let (centre, radius) = sphere(model, vertices.iter().copied());
        Cluster {
            parts: merge(&self.parts, &other.parts),
            triangles: merge(&self.triangles, &other.triangles),
            vertices,
            centre,
            radius,
        }
    }

    /// The gap between this cluster's bounding sphere and `other`'s, in model units (negative
    /// where they overlap).
    pub fn gap_to(&self, other: &Cluster) -> f64 {
        gap_between((self.centre, self.radius), (other.centre, other.radius))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::boxes;

    #[test]
    fn parts_closer_than_their_size_stay_one_cluster() {
        // Unit cubes (spheres of radius 0.87): the second touches the first, the third's sphere
        // is 1.27 from the second's (under its diameter, 1.73), the fourth is far from all.
        let model = boxes(&[
            ([0.0; 3], [1.0; 3]),
            ([1.0, 0.0, 0.0], [2.0, 1.0, 1.0]),
            ([4.0, 0.0, 0.0], [5.0, 1.0, 1.0]),
            ([0.0, 30.0, 0.0], [1.0, 31.0, 1.0]),
        ]);
        let found = clusters(&model, DEFAULT_GAP);
        let parts: Vec<Vec<u32>> = found.iter().map(|c| c.parts.clone()).collect();
        assert_eq!(parts, [vec![0, 8, 16], vec![24]]);
        assert_eq!(found[0].triangles, (0..36).collect::<Vec<u32>>());
        assert_eq!(found[1].vertices, (24..32).collect::<Vec<u32>>());
        // A smaller gap lets the third cube go; gap 0 keeps only spheres that meet together.
        assert_eq!(clusters(&model, 0.5).len(), 3);
        let own = found[1].mesh(&model);
        assert_eq!(own.positions(), &model.positions()[24..32]);
        assert_eq!(own.triangles(), boxes(&[([0.0; 3], [1.0; 3])]).triangles());
    }

    #[test]
    fn one_part_and_clouds_are_one_cluster_of_everything() {
        let model = boxes(&[([0.0; 3], [1.0; 3])]);
        let one = clusters(&model, DEFAULT_GAP);
        assert_eq!(one.len(), 1);
        assert_eq!(one[0].mesh(&model), model);
        let cloud = Mesh::new(vec![[0.0; 3], [100.0, 0.0, 0.0]], vec![]).unwrap();
        assert_eq!(clusters(&cloud, DEFAULT_GAP)[0].vertices, [0, 1]);
    }

    #[test]
    fn an_unused_vertex_goes_with_the_nearest_cluster() {
        let two = boxes(&[([0.0; 3], [1.0; 3]), ([50.0, 0.0, 0.0], [51.0, 1.0, 1.0])]);
        let mut positions = two.positions().to_vec();
        positions.push([45.0, 0.0, 0.0]);
        let model = Mesh::new(positions, two.triangles().to_vec()).unwrap();
        let found = clusters(&model, DEFAULT_GAP);
        assert_eq!(found.len(), 2);
        assert!(found[1].vertices.contains(&16), "{:?}", found[1].vertices);
        let joined = found[0].joined(&found[1], &model);
        assert_eq!(joined.mesh(&model), model);
    }
}
