//! Spurious handles (ours; DESIGN "Tightness and quality at a budget": the cage's genus is
//! never above the model's): filler boxes that close the tunnels the union of the leaf boxes
//! has and the model has not.
//!
//! Where the boxes of parts that lie close together overlap (two tentacles of the octopus, the
//! cow's neck and a leg), their union can run around empty space: a handle of the cage that
//! the model does not have, and that a deformer drags along. The boxes are convex, so their
//! union has the topology of their nerve (the nerve theorem): one vertex per box, an edge per
//! pair of boxes that meet, a triangle per triple that meets. The nerve's first Betti number
//! (over GF(2)) counts the independent tunnels of the union, which is the genus of its outer
//! surface (the union drops inner voids, which can only lower it).
//!
//! While that count is above the model's genus ([`crate::mesh::Mesh::genus`]), one filler box
//! is added. A ring of boxes around a tunnel is a cycle of the nerve that bounds no triangles;
//! the candidates are the shortest cycle through each edge and the fundamental cycles of a
//! breadth-first tree (these span every cycle, so a ring is always among them). A ring's
//! filler holds a point inside the intersection of each pair of neighbours in the ring, grown
//! by a pad: one box around them all, or a disk of thin boxes spanning the ring. It meets every
//! such pair, so the ring bounds in the nerve and its tunnel is filled. The candidate of least
//! volume that lowers the count is kept, and the search starts over with the filler's boxes as
//! more boxes. Filling only adds to the union: the model stays strictly inside it, and no
//! guard can fail because of it.
//!
//! The count is taken on the leaf boxes, before merging. The pipeline measures the genus of the
//! union that is actually built, merges and all (`Cage::metrics.cage_genus`).

use crate::obb::{AxisBounds, Obb};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet, VecDeque};

/// Parameters of the handle filling (ours; the paper does not look at the cage's genus).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandleParams {
    /// Fill the tunnels the union of boxes has beyond the model's genus. Default true;
    /// `--keep-handles` and the paper profile turn it off.
    pub enabled: bool,
    /// How far a filler reaches beyond the points it must hold, in voxels (a fraction of the
    /// voxel edge). Range (0, 10]. Default 0.5 (ours): half a voxel gives every filler some
    /// thickness where the points of a ring lie in one plane, and adds little volume.
    pub pad_voxels: f64,
}

impl Default for HandleParams {
    fn default() -> Self {
        HandleParams {
            enabled: true,
            pad_voxels: 0.5,
        }
    }
}

/// Bad handle parameters.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum HandleError {
    /// The pad is out of its range.
    #[error("invalid filler pad {0} voxels: expected a value in (0, 10]")]
    BadPad(f64),
}

impl HandleParams {
    /// The paper's method: no filling (the paper does not look at the cage's genus).
    pub fn paper() -> HandleParams {
        HandleParams {
            enabled: false,
            ..HandleParams::default()
        }
    }

    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<(), HandleError> {
        if !(self.pad_voxels > 0.0 && self.pad_voxels <= 10.0) {
            return Err(HandleError::BadPad(self.pad_voxels));
        }
        Ok(())
    }
}

/// What the handle filling found and did.
#[derive(Debug, Clone, Default, Serialize)]
pub struct HandleReport {
    /// Genus of the union of the leaf boxes (the first Betti number of their nerve), before
    /// any filler.
    pub boxes_genus: usize,
    /// The genus the union may keep: the model's ([`crate::mesh::Mesh::genus`]; 0 for a point
    /// cloud).
    pub allowed_genus: usize,
    /// Filler boxes added.
    pub fillers: usize,
    /// Genus of the union of the leaf boxes and the fillers: above `allowed_genus` only where
    /// no filler lowered it (or with the filling off).
    pub boxes_genus_after: usize,
}

/// A filler and the ring of boxes whose tunnel it closes.
#[derive(Debug, Clone, PartialEq)]
pub struct Filler {
    /// Its boxes: one, or the pieces of a disk spanning the ring.
    pub boxes: Vec<Obb>,
    /// The ring, in order: indices into the boxes given to [`fill_handles`]; a box of an
    /// earlier filler is numbered after them, in the order the fillers' boxes were added.
    pub ring: Vec<usize>,
}

/// Adds filler boxes until the union of `boxes` and the fillers has genus at most `allowed`,
/// or no filler lowers it further (see the module documentation). `voxel` is the voxel edge
/// (model units), the unit of the pad. Deterministic: the same boxes give the same fillers.
pub fn fill_handles(
    boxes: &[Obb],
    allowed: usize,
    voxel: f64,
    params: &HandleParams,
) -> (Vec<Filler>, HandleReport) {
    // Touching counts as meeting; near touching too, within a little over the union's outward
    // rounding of the boxes (about 2^-24 of the largest coordinate).
    let largest = boxes
        .iter()
        .flat_map(|b| b.lo.iter().chain(&b.hi))
        .fold(0.0f64, |m, x| m.max(x.abs()));
    let mut nerve = Nerve::new(1e-7 * largest.max(f64::MIN_POSITIVE));
    for b in boxes {
        nerve.add(*b);
    }
    let genus = nerve.b1();
    let mut report = HandleReport {
        boxes_genus: genus,
        allowed_genus: allowed,
        fillers: 0,
        boxes_genus_after: genus,
    };
    let mut fillers = Vec::new();
    if !params.enabled {
        return (fillers, report);
    }
    let pad = params.pad_voxels * voxel;
    while report.boxes_genus_after > allowed {
        let kept = nerve.candidates(pad).into_iter().find_map(|f| {
            let mut trial = nerve.clone();
            for b in &f.boxes {
                trial.add(*b);
            }
            let genus = trial.b1();
            (genus < report.boxes_genus_after).then_some((trial, f, genus))
        });
        let Some((next, filler, genus)) = kept else {
            break;
        };
        nerve = next;
        fillers.push(filler);
        report.boxes_genus_after = genus;
    }
    report.fillers = fillers.len();
    (fillers, report)
}

/// The nerve of a set of boxes, up to its triangles, with the triangles' boundaries reduced to
/// a basis over GF(2).
#[derive(Debug, Clone)]
struct Nerve {
    /// How far outside a plane a point may lie and still count as on it, model units.
    tol: f64,
    boxes: Vec<Obb>,
    /// Centre and half diagonal of each box, for a quick test.
    spheres: Vec<(DVec3, f64)>,
    /// Per box, its neighbours and the edge to each, in the order they were found.
    neighbours: Vec<Vec<(usize, usize)>>,
    /// Edges `(a, b)`, `a < b`, with the corners of the intersection of the two boxes.
    edges: Vec<(usize, usize)>,
    meets: Vec<Vec<DVec3>>,
    edge_of: BTreeMap<(usize, usize), usize>,
    /// Boundaries of the triangles, as edge sets, reduced: each row under its highest edge.
    boundaries: BTreeMap<usize, Vec<u64>>,
}

impl Nerve {
    fn new(tol: f64) -> Nerve {
        Nerve {
            tol,
            boxes: Vec::new(),
            spheres: Vec::new(),
            neighbours: Vec::new(),
            edges: Vec::new(),
            meets: Vec::new(),
            edge_of: BTreeMap::new(),
            boundaries: BTreeMap::new(),
        }
    }

    /// Adds a box with its edges to every box it meets and the triangles those make.
    fn add(&mut self, b: Obb) {
        let s = self.boxes.len();
        let sphere = (b.center(), 0.5 * b.diagonal());
        self.boxes.push(b);
        self.spheres.push(sphere);
        self.neighbours.push(Vec::new());
        let mut found = Vec::new();
        for o in 0..s {
            let (c, r) = self.spheres[o];
            if c.distance(sphere.0) > r + sphere.1 + self.tol {
                continue;
            }
            let corners = meet(&[self.boxes[o], b], self.tol);
            if corners.is_empty() {
                continue;
            }
            let e = self.edges.len();
            self.edges.push((o, s));
            self.meets.push(corners);
            self.edge_of.insert((o, s), e);
            self.neighbours[o].push((s, e));
            self.neighbours[s].push((o, e));
            found.push((o, e));
        }
        for (x, &(a, ea)) in found.iter().enumerate() {
            for &(o, eo) in &found[x + 1..] {
                let Some(&e) = self.edge_of.get(&(a, o)) else {
                    continue;
                };
                if self.meets_box(e, &b) {
                    let row = bits(&[ea, eo, e]);
                    self.reduce_into_basis(row);
                }
            }
        }
    }

    /// Whether the intersection of edge `e`'s two boxes meets box `b`.
    fn meets_box(&self, e: usize, b: &Obb) -> bool {
        let corners = &self.meets[e];
        let planes = planes(b);
        if corners
            .iter()
            .any(|p| planes.iter().all(|&(n, d)| n.dot(*p) <= d + self.tol))
        {
            return true;
        }
        if planes
            .iter()
            .any(|&(n, d)| corners.iter().all(|p| n.dot(*p) > d + self.tol))
        {
            return false;
        }
        let (x, y) = self.edges[e];
        !meet(&[self.boxes[x], self.boxes[y], *b], self.tol).is_empty()
    }

    /// Reduces `row` by the basis and keeps what is left, if anything.
    fn reduce_into_basis(&mut self, row: Vec<u64>) {
        if let Some((pivot, rest)) = self.reduce(row) {
            self.boundaries.insert(pivot, rest);
        }
    }

    /// `row` reduced by the basis: `None` when it is a sum of triangle boundaries, else its
    /// highest edge and what is left.
    fn reduce(&self, mut row: Vec<u64>) -> Option<(usize, Vec<u64>)> {
        loop {
            let pivot = highest(&row)?;
            match self.boundaries.get(&pivot) {
                Some(r) => {
                    for (w, x) in row.iter_mut().zip(r) {
                        *w ^= x;
                    }
                }
                None => return Some((pivot, row)),
            }
        }
    }

    /// The first Betti number: independent cycles of the graph that bound no triangles.
    fn b1(&self) -> usize {
        let mut root: Vec<usize> = (0..self.boxes.len()).collect();
        fn find(r: &mut [usize], mut x: usize) -> usize {
            while r[x] != x {
                r[x] = r[r[x]];
                x = r[x];
            }
            x
        }
        let mut cycles = 0usize;
        for &(a, b) in &self.edges {
            let (a, b) = (find(&mut root, a), find(&mut root, b));
            if a == b {
                cycles += 1;
            } else {
                root[a.max(b)] = a.min(b);
            }
        }
        cycles.saturating_sub(self.boundaries.len())
    }

    /// Fillers for the rings that bound nothing yet, least volume first (see the module
    /// documentation).
    fn candidates(&self, pad: f64) -> Vec<Filler> {
        let mut rings: Vec<(Vec<usize>, Vec<usize>)> = Vec::new();
        for e in 0..self.edges.len() {
            let (u, v) = self.edges[e];
            if let Some(path) = self.shortest_path(u, v, e) {
                rings.push(self.closed(path, e));
            }
        }
        rings.extend(self.fundamental_cycles());
        let mut seen = BTreeSet::new();
        let mut fillers: Vec<(f64, Filler)> = Vec::new();
        for (ring, ring_edges) in rings {
            let mut key = ring_edges.clone();
            key.sort_unstable();
            if !seen.insert(key) || self.reduce(bits(&ring_edges)).is_none() {
                continue;
            }
            for boxes in self.fillers(&ring, &ring_edges, pad) {
                let volume = boxes.iter().map(Obb::volume).sum::<f64>();
                fillers.push((
                    volume,
                    Filler {
                        boxes,
                        ring: ring.clone(),
                    },
                ));
            }
        }
        fillers.sort_by(|a, b| a.0.total_cmp(&b.0).then_with(|| a.1.ring.cmp(&b.1.ring)));
        fillers.into_iter().map(|(_, f)| f).collect()
    }

    /// The ring of `path` (from one end of edge `e` to the other) closed by `e`: its boxes and
    /// its edges.
    fn closed(&self, path: Vec<usize>, e: usize) -> (Vec<usize>, Vec<usize>) {
        let mut ring_edges: Vec<usize> = path
            .windows(2)
            .map(|w| self.edge_of[&(w[0].min(w[1]), w[0].max(w[1]))])
            .collect();
        ring_edges.push(e);
        (path, ring_edges)
    }

    /// The fewest-edge path from `u` to `v` that does not use edge `skip`, if any.
    fn shortest_path(&self, u: usize, v: usize, skip: usize) -> Option<Vec<usize>> {
        let mut from = vec![usize::MAX; self.boxes.len()];
        from[u] = u;
        let mut queue = VecDeque::from([u]);
        while let Some(x) = queue.pop_front() {
            if x == v {
                let mut path = vec![v];
                while *path.last().expect("nonempty") != u {
                    path.push(from[*path.last().expect("nonempty")]);
                }
                path.reverse();
                return Some(path);
            }
            for &(y, e) in &self.neighbours[x] {
                if e != skip && from[y] == usize::MAX {
                    from[y] = x;
                    queue.push_back(y);
                }
            }
        }
        None
    }

    /// The fundamental cycles of a breadth-first forest: one per edge off the forest.
    fn fundamental_cycles(&self) -> Vec<(Vec<usize>, Vec<usize>)> {
        let n = self.boxes.len();
        let (mut parent, mut depth) = (vec![usize::MAX; n], vec![0usize; n]);
        let mut tree_edge = vec![false; self.edges.len()];
        for start in 0..n {
            if parent[start] != usize::MAX {
                continue;
            }
            parent[start] = start;
            let mut queue = VecDeque::from([start]);
            while let Some(x) = queue.pop_front() {
                for &(y, e) in &self.neighbours[x] {
                    if parent[y] == usize::MAX {
                        parent[y] = x;
                        depth[y] = depth[x] + 1;
                        tree_edge[e] = true;
                        queue.push_back(y);
                    }
                }
            }
        }
        (0..self.edges.len())
            .filter(|&e| !tree_edge[e])
            .map(|e| {
                let (mut a, mut b) = self.edges[e];
                let (mut up, mut down) = (vec![a], vec![b]);
                while a != b {
                    if depth[a] >= depth[b] {
                        a = parent[a];
                        up.push(a);
                    } else {
                        b = parent[b];
                        down.push(b);
                    }
                }
                down.pop();
                up.extend(down.into_iter().rev());
                // `up` runs from one end of `e` over the forest to the other.
                self.closed(up, e)
            })
            .collect()
    }

    /// The two fillers of a ring. Both hold a point of each ring edge's intersection (see
    /// [`Nerve::contacts`]) grown by `pad`, in boxes in the frame of one of the ring's boxes
    /// (the smallest such box each time): one box around all the points; and a disk spanning
    /// the ring, a fan of triangles from the point whose fan has the least area, one box around
    /// each triangle. Consecutive points lie in one box of the ring, so the disk's rim runs
    /// inside the ring. Frames of the ring's own boxes keep the fillers' faces parallel to
    /// theirs: oblique frames (the points' principal axes, each triangle's plane) gave smaller
    /// fillers but sliver facets that broke after rounding (the cow's cage failed its check).
    fn fillers(&self, ring: &[usize], ring_edges: &[usize], pad: f64) -> Vec<Vec<Obb>> {
        let points = self.contacts(ring_edges);
        let padded = |axes: [DVec3; 3], points: &[DVec3]| {
            let mut bounds = AxisBounds::new(axes);
            for &p in points {
                bounds.add_cube(p, DVec3::splat(pad));
            }
            bounds.to_obb()
        };
        let frames: Vec<[DVec3; 3]> = ring.iter().map(|&r| self.boxes[r].axes).collect();
        let smallest = |frames: &[[DVec3; 3]], points: &[DVec3]| {
            frames
                .iter()
                .filter_map(|&axes| padded(axes, points))
                .min_by(|a, b| a.volume().total_cmp(&b.volume()))
        };
        let Some(single) = smallest(&frames, &points) else {
            return Vec::new();
        };
        let k = points.len();
        let area = |a: DVec3, b: DVec3, c: DVec3| 0.5 * (b - a).cross(c - a).length();
        let fan = |apex: usize| (1..k - 1).map(move |j| (apex, (apex + j) % k, (apex + j + 1) % k));
        let apex = (0..k)
            .min_by(|&a, &b| {
                let total = |apex| {
                    fan(apex)
                        .map(|(x, y, z)| area(points[x], points[y], points[z]))
                        .sum::<f64>()
                };
                total(a).total_cmp(&total(b))
            })
            .expect("a ring has points");
        let disk: Option<Vec<Obb>> = fan(apex)
            .map(|(x, y, z)| smallest(&frames, &[points[x], points[y], points[z]]))
            .collect();
        std::iter::once(vec![single]).chain(disk).collect()
    }

    /// One point in the intersection of each ring edge's two boxes: the corner of that
    /// intersection nearest the centre of the ring (the mean of the intersections' centroids),
    /// so that the filler spans the ring's hole and not the ring's boxes.
    fn contacts(&self, ring_edges: &[usize]) -> Vec<DVec3> {
        let centroid = |c: &[DVec3]| c.iter().fold(DVec3::ZERO, |s, &p| s + p) / c.len() as f64;
        let centre = ring_edges
            .iter()
            .map(|&e| centroid(&self.meets[e]))
            .fold(DVec3::ZERO, |s, p| s + p)
            / ring_edges.len() as f64;
        ring_edges
            .iter()
            .map(|&e| {
                *self.meets[e]
                    .iter()
                    .min_by(|a, b| {
                        a.distance_squared(centre)
                            .total_cmp(&b.distance_squared(centre))
                    })
                    .expect("an edge's boxes meet")
            })
            .collect()
    }
}

/// The six planes of a box, as (outward unit normal, offset): inside is `n . p <= d`.
fn planes(b: &Obb) -> [(DVec3, f64); 6] {
    std::array::from_fn(|i| {
        let k = i / 2;
        if i % 2 == 0 {
            (b.axes[k], b.hi[k])
        } else {
            (-b.axes[k], -b.lo[k])
        }
    })
}

/// The corners of the intersection of `boxes` (every point where three of their planes meet
/// and no plane has it more than `tol` outside), empty when the boxes do not meet.
fn meet(boxes: &[Obb], tol: f64) -> Vec<DVec3> {
    let all: Vec<(DVec3, f64)> = boxes.iter().flat_map(planes).collect();
    let mut corners = Vec::new();
    for i in 0..all.len() {
        for j in i + 1..all.len() {
            let nij = all[i].0.cross(all[j].0);
            if nij.length_squared() < 1e-18 {
                continue;
            }
            for l in j + 1..all.len() {
                let (a, b, c) = (all[i], all[j], all[l]);
                let det = a.0.dot(b.0.cross(c.0));
                if det.abs() < 1e-9 {
                    continue;
                }
                let p = (b.0.cross(c.0) * a.1 + c.0.cross(a.0) * b.1 + nij * c.1) / det;
                if all.iter().all(|&(n, d)| n.dot(p) <= d + tol) {
                    corners.push(p);
                }
            }
        }
    }
    corners
}

/// The edge set `edges` as a bit row.
fn bits(edges: &[usize]) -> Vec<u64> {
    let mut row = vec![0u64; edges.iter().max().map_or(0, |m| m / 64 + 1)];
    for &e in edges {
        row[e / 64] ^= 1 << (e % 64);
    }
    row
}

/// The highest set bit of a row, if any.
fn highest(row: &[u64]) -> Option<usize> {
    row.iter()
        .enumerate()
        .rev()
        .find(|(_, &w)| w != 0)
        .map(|(i, w)| 64 * i + 63 - w.leading_zeros() as usize)
}

impl std::ops::AddAssign<&HandleReport> for HandleReport {
    /// Adds the report of another cluster's boxes: every figure summed.
    fn add_assign(&mut self, other: &HandleReport) {
        self.boxes_genus += other.boxes_genus;
        self.allowed_genus += other.allowed_genus;
        self.fillers += other.fillers;
        self.boxes_genus_after += other.boxes_genus_after;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::aabb;

    /// Four bars around the square hole [1, 3] x [1, 3] (a picture frame, thickness 1).
    fn frame() -> Vec<Obb> {
        vec![
            aabb([0.0, 0.0, 0.0], [4.0, 1.0, 1.0]),
            aabb([0.0, 3.0, 0.0], [4.0, 4.0, 1.0]),
            aabb([0.0, 0.0, 0.0], [1.0, 4.0, 1.0]),
            aabb([3.0, 0.0, 0.0], [4.0, 4.0, 1.0]),
        ]
    }

    #[test]
    fn a_frame_of_boxes_has_one_tunnel_and_a_filler_closes_it() {
        let boxes = frame();
        let (fillers, report) = fill_handles(&boxes, 0, 0.1, &HandleParams::default());
        assert_eq!(report.boxes_genus, 1);
        assert_eq!(report.boxes_genus_after, 0);
        assert_eq!(fillers.len(), 1);
        // The filler spans the hole: it holds its centre.
        let holds = |b: &Obb| (0..2).all(|k| b.lo[k] < 2.0 && b.hi[k] > 2.0);
        assert!(fillers[0].boxes.iter().any(holds), "{:?}", fillers[0]);
        assert_eq!(fillers[0].ring.len(), 4);
        // A model of genus 1 may keep it; with the filling off it stays.
        let (kept, report) = fill_handles(&boxes, 1, 0.1, &HandleParams::default());
        assert!(kept.is_empty() && report.boxes_genus_after == 1);
        let off = HandleParams::paper();
        assert!(fill_handles(&boxes, 0, 0.1, &off).0.is_empty());
    }

    #[test]
    fn a_ring_around_a_filled_centre_or_an_open_chain_has_no_tunnel() {
        let mut boxes = frame();
        boxes.push(aabb([0.5, 0.5, 0.0], [3.5, 3.5, 1.0]));
        assert_eq!(
            fill_handles(&boxes, 0, 0.1, &HandleParams::default())
                .1
                .boxes_genus,
            0
        );
        // Three of the four bars: a U, no tunnel; a box touching the U's ends only along a face
        // still closes the ring.
        let u = &frame()[..3];
        assert_eq!(
            fill_handles(u, 0, 0.1, &HandleParams::default())
                .1
                .boxes_genus,
            0
        );
        let mut closed = u.to_vec();
        closed.push(aabb([4.0, 0.0, 0.0], [5.0, 4.0, 1.0]));
        assert_eq!(
            fill_handles(&closed, 0, 0.1, &HandleParams::default())
                .1
                .boxes_genus,
            1
        );
        // Boxes whose corners only come near each other's do not meet.
        let apart = [
            aabb([0.0; 3], [1.0; 3]),
            aabb([1.001, 0.0, 0.0], [2.0, 1.0, 1.0]),
        ];
        assert!(meet(&apart, 1e-7).is_empty());
    }

    #[test]
    fn two_frames_have_two_tunnels_and_each_gets_a_filler() {
        let mut boxes = frame();
        for b in frame() {
            let mut b = b;
            b.lo[2] += 5.0;
            b.hi[2] += 5.0;
            boxes.push(b);
        }
        let (fillers, report) = fill_handles(&boxes, 0, 0.1, &HandleParams::default());
        assert_eq!((report.boxes_genus, report.boxes_genus_after), (2, 0));
        assert_eq!(fillers.len(), 2);
        let (_, one) = fill_handles(&boxes, 1, 0.1, &HandleParams::default());
        assert_eq!((one.fillers, one.boxes_genus_after), (1, 1));
    }
}
