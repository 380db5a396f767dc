//! Bridged gaps (ours, DESIGN "Metrics"): how much of the empty space between the parts of a
//! model a cage fills. A cage that fills the gap between two legs cannot pose them apart.
//!
//! **Gap points** are points of the model's bounding box outside the model, at least g from
//! it, with the model within L on two nearly opposite sides: the direction to the nearest model
//! point and the direction to some model point within L have a cosine below -0.7 ([`OPPOSITE`]).
//! g and L are fractions of the bounding box's diagonal ([`GapParams`]). **Bridged** is the
//! fraction of the gap points inside the cage.
//!
//! The estimate is deterministic: [`BOX_POINTS`] points uniform in the box from a fixed seed;
//! a stratified surface sample (each triangle cut into m x m equal triangles, m set by its
//! area, one sample at each centroid, weighted by its area) for the distances; the model's
//! winding number as the dipole sum of the samples (the near ones one by one, the far ones
//! summed by cell and by block of cells), and the cage's exact winding number (the solid angles
//! of its triangles). In the opposite-side test, each cell of the grid (side g, or a hundredth
//! of the diagonal where g is smaller) stands for its samples by their centroid. The model's gap points are found once per model ([`GapPoints`]); each cage
//! then costs one winding number per gap point.

use crate::mesh::Mesh;
// The winding number of a closed triangle surface, as the merge judges inside and outside.
use crate::stages::merge::winding_number;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use thiserror::Error;

/// Points drawn in the model's bounding box.
pub const BOX_POINTS: usize = 50_000;

/// The seed of the box points (SplitMix64): the same points on every run and machine.
pub const SEED: u64 = 0x6761_7073;

/// Cosine below which two directions count as opposite sides.
pub const OPPOSITE: f64 = -0.7;

/// Surface samples per g along a side: with a spacing of g / 2 (and one sample kept per cube
/// of that side), the sampled distance of a point about g from the surface is within about
/// 15% of g of the true one.
const SAMPLES_PER_GAP: f64 = 2.0;

/// Most surface samples; past it the spacing grows.
const MAX_SURFACE_SAMPLES: usize = 400_000;

/// Most grid cells along the box's diagonal.
const MAX_CELLS_PER_DIAGONAL: f64 = 100.0;

/// Cells per side of a block, the far field's coarser unit.
const BLOCK: usize = 4;

/// What makes a gap point (ours, DESIGN "Metrics").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GapParams {
    /// g: a gap point is at least this far from the model, as a fraction of the diagonal of
    /// the model's axis-aligned bounding box. Default 0.015 (about one voxel at the default
    /// resolution); in (0, `reach_of_diagonal`).
    pub min_gap_of_diagonal: f64,
    /// L: the model must lie within this distance on two nearly opposite sides of a gap
    /// point, as a fraction of the same diagonal. Default 0.08; in (`min_gap_of_diagonal`, 1].
    pub reach_of_diagonal: f64,
}

impl Default for GapParams {
    fn default() -> Self {
        GapParams {
            min_gap_of_diagonal: 0.015,
            reach_of_diagonal: 0.08,
        }
    }
}

/// A gap definition that cannot be measured.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("invalid gap sizes g = {g}, L = {l}: expected 0 < g < L <= 1 (fractions of the diagonal)")]
pub struct GapParamsError {
    /// g as given.
    pub g: f64,
    /// L as given.
    pub l: f64,
}

impl GapParams {
    /// Checks 0 < g < L <= 1.
    pub fn validate(&self) -> Result<(), GapParamsError> {
        let (g, l) = (self.min_gap_of_diagonal, self.reach_of_diagonal);
        if g > 0.0 && g < l && l <= 1.0 {
            Ok(())
        } else {
            Err(GapParamsError { g, l })
        }
    }
}

/// The gap points of a model, found once ([`gap_points`]) and tested against each cage.
#[derive(Debug, Clone, Default)]
pub struct GapPoints {
    /// The gap points, model units.
    pub points: Vec<[f64; 3]>,
}

impl GapPoints {
    /// The fraction of the gap points inside `cage` (winding number above one half), or
    /// `None` when the model has no gap point.
    pub fn bridged(&self, cage: &Mesh) -> Option<f64> {
        if self.points.is_empty() {
            return None;
        }
        let inside = self.inside(cage).iter().filter(|&&b| b).count();
        Some(inside as f64 / self.points.len() as f64)
    }

    /// For each gap point, whether it is inside `cage`.
    pub fn inside(&self, cage: &Mesh) -> Vec<bool> {
        let p = cage.positions();
        let triangles: Vec<[DVec3; 3]> = cage
            .triangles()
            .iter()
            .map(|t| t.map(|i| DVec3::from_array(p[i as usize])))
            .collect();
        self.points
            .iter()
            .map(|&q| winding_number(&triangles, DVec3::from_array(q)).abs() > 0.5)
            .collect()
    }
}

/// The gap points of `model` (see the module doc), on up to `threads` threads (the same points
/// with any count). Empty for a model without triangles of positive area.
pub fn gap_points(model: &Mesh, params: &GapParams, threads: u32) -> GapPoints {
    gap_points_until(model, params, threads, &|| false)
}

/// [`gap_points`], given up (none found) as soon as `stop` says so: it is asked every
/// thousand points.
pub(crate) fn gap_points_until(
    model: &Mesh,
    params: &GapParams,
    threads: u32,
    stop: &(dyn Fn() -> bool + Sync),
) -> GapPoints {
    let [lo, hi] = model.bounds();
    let (lo, hi) = (DVec3::from_array(lo), DVec3::from_array(hi));
    let diagonal = (hi - lo).length();
    if !(diagonal.is_finite() && diagonal > 0.0) || params.validate().is_err() {
        return GapPoints::default();
    }
    let g = params.min_gap_of_diagonal * diagonal;
    let l = params.reach_of_diagonal * diagonal;
    let samples = merged(
        surface_samples(model, g / SAMPLES_PER_GAP),
        g / SAMPLES_PER_GAP,
    );
    if samples.is_empty() {
        return GapPoints::default();
    }
    // The model's orientation: the winding number inside is +1 for outward normals.
    let orientation = if model.signed_volume() < 0.0 {
        -1.0
    } else {
        1.0
    };
    // Cells of side g, but no more than about 100 along the diagonal: the memory stays small
    // for a small g.
    let cell = g.max(diagonal / MAX_CELLS_PER_DIAGONAL);
    let margin = DVec3::splat(l + cell);
    let grid = Grid::new(samples, lo - margin, hi + margin, cell, l);
    // In cell order, so that each point's search starts from the nearest sample of the one
    // before (a point near it): most searches are then short.
    let mut points = box_points(lo, hi);
    points.sort_by_cached_key(|&q| grid.index(grid.coords(q)));
    let verdicts = verdicts(&grid, orientation);
    let tree = KdTree::new(grid.samples.iter().map(|s| s.point).collect());
    let finder = Finder {
        grid: &grid,
        tree: &tree,
        verdicts: &verdicts,
        g,
        l,
        orientation,
    };
    let chunks = threads.clamp(1, 8) as usize;
    let per = points.len().div_ceil(chunks);
    let found: Vec<Vec<[f64; 3]>> = if chunks == 1 {
        vec![finder.gaps(&points, stop)]
    } else {
        std::thread::scope(|scope| {
            let handles: Vec<_> = points
                .chunks(per)
                .map(|part| scope.spawn(|| finder.gaps(part, stop)))
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
                .collect()
        })
    };
    if stop() {
        return GapPoints::default();
    }
    GapPoints {
        points: found.concat(),
    }
}

/// [`BOX_POINTS`] points uniform in the box `[lo, hi]`, from [`SEED`].
fn box_points(lo: DVec3, hi: DVec3) -> Vec<DVec3> {
    let mut uniform = crate::sample::uniform_numbers(SEED);
    (0..BOX_POINTS)
        .map(|_| {
            let (x, y, z) = (uniform(), uniform(), uniform());
            lo + (hi - lo) * DVec3::new(x, y, z)
        })
        .collect()
}

/// `samples` merged by cubes of side `spacing`: one sample per cube, at the point of its
/// largest sample (a point of the surface, so that no distance is measured to a point off it,
/// as a centroid by a sharp edge would be), with their summed area vector. A dense model
/// (triangles much smaller than the spacing) then has no more samples than a coarse one of
/// the same area.
fn merged(samples: Vec<Sample>, spacing: f64) -> Vec<Sample> {
    let key = |p: DVec3| {
        let c = (p / spacing).floor();
        (c.x as i64, c.y as i64, c.z as i64)
    };
    // Per cube: the largest sample's area and point, and the summed area vector.
    let mut cubes: std::collections::BTreeMap<(i64, i64, i64), (f64, DVec3, DVec3)> =
        std::collections::BTreeMap::new();
    for s in &samples {
        let w = s.area.length();
        let e = cubes
            .entry(key(s.point))
            .or_insert((-1.0, s.point, DVec3::ZERO));
        if w > e.0 {
            (e.0, e.1) = (w, s.point);
        }
        e.2 += s.area;
    }
    cubes
        .into_values()
        .map(|(_, point, area)| Sample { point, area })
        .collect()
}

/// A surface sample: a point and its area vector (area times unit outward normal).
#[derive(Debug, Clone, Copy)]
struct Sample {
    point: DVec3,
    area: DVec3,
}

/// The stratified sample with spacing about `spacing` (grown past [`MAX_SURFACE_SAMPLES`]).
fn surface_samples(model: &Mesh, spacing: f64) -> Vec<Sample> {
    let p = model.positions();
    let triangles: Vec<(DVec3, DVec3, DVec3, DVec3)> = model
        .triangles()
        .iter()
        .filter_map(|t| {
            let [a, b, c] = t.map(|i| DVec3::from_array(p[i as usize]));
            let area = 0.5 * (b - a).cross(c - a);
            (area.length() > 0.0).then_some((a, b, c, area))
        })
        .collect();
    let cuts = |spacing: f64| -> Vec<usize> {
        triangles
            .iter()
            .map(|t| {
                let k = t.3.length() / (spacing * spacing);
                (k.sqrt().ceil() as usize).clamp(1, 1000)
            })
            .collect()
    };
    let mut spacing = spacing;
    let mut m = cuts(spacing);
    while m.iter().map(|&m| m * m).sum::<usize>() > MAX_SURFACE_SAMPLES {
        spacing *= 1.5;
        m = cuts(spacing);
    }
    let mut out = Vec::new();
    for (&(a, b, c, area), &m) in triangles.iter().zip(&m) {
        let (u, v) = ((b - a) / m as f64, (c - a) / m as f64);
        let weight = area / (m * m) as f64;
        for i in 0..m {
            for j in 0..m - i {
                // The upward sub-triangle at (i, j), then the downward one beside it.
                let up = a + u * (i as f64 + 1.0 / 3.0) + v * (j as f64 + 1.0 / 3.0);
                out.push(Sample {
                    point: up,
                    area: weight,
                });
                if i + j + 1 < m {
                    let down = a + u * (i as f64 + 2.0 / 3.0) + v * (j as f64 + 2.0 / 3.0);
                    out.push(Sample {
                        point: down,
                        area: weight,
                    });
                }
            }
        }
    }
    out
}

/// The surface samples in a uniform grid of cells of side g, with what each cell and each
/// block of [`BLOCK`]^3 cells sums up for the far field.
struct Grid {
    lo: DVec3,
    cell: f64,
    dims: [usize; 3],
    /// The samples, ordered by cell; cell `k`'s are `samples[start[k]..start[k + 1]]`.
    samples: Vec<Sample>,
    start: Vec<u32>,
    /// Per cell: Chebyshev distance, in cells, to the nearest cell with samples (capped).
    ring: Vec<u16>,
    /// Per cell with samples: the area-weighted centroid and the summed area vector.
    summary: Vec<Sample>,
    /// Per block: its cells with samples (indices into the cells), and its summary.
    block_dims: [usize; 3],
    block_start: Vec<u32>,
    block_cells: Vec<u32>,
    block_summary: Vec<Sample>,
    /// The blocks with samples.
    occupied_blocks: Vec<u32>,
}

impl Grid {
    fn new(samples: Vec<Sample>, lo: DVec3, hi: DVec3, cell: f64, reach: f64) -> Grid {
        let dims = ((hi - lo) / cell)
            .ceil()
            .to_array()
            .map(|d| (d as usize).max(1));
        let n = dims[0] * dims[1] * dims[2];
        let index_of = |p: DVec3| {
            let [x, y, z] = cell_coords(lo, cell, dims, p);
            x + dims[0] * (y + dims[1] * z)
        };
        // Counting sort of the samples by cell.
        let cells: Vec<usize> = samples.iter().map(|s| index_of(s.point)).collect();
        let mut start = vec![0u32; n + 1];
        for &c in &cells {
            start[c + 1] += 1;
        }
        for k in 0..n {
            start[k + 1] += start[k];
        }
        let mut next = start.clone();
        let mut sorted = vec![
            Sample {
                point: DVec3::ZERO,
                area: DVec3::ZERO
            };
            samples.len()
        ];
        for (s, &c) in samples.iter().zip(&cells) {
            sorted[next[c] as usize] = *s;
            next[c] += 1;
        }
        let summary: Vec<Sample> = (0..n)
            .map(|k| summarize(&sorted[start[k] as usize..start[k + 1] as usize]))
            .collect();
        // Rings: a breadth-first search over the 26 neighbours from every cell with samples.
        let cap = ((reach / cell).ceil() as u16).saturating_add(2);
        let mut ring = vec![cap; n];
        let mut queue = VecDeque::new();
        for k in 0..n {
            if start[k + 1] > start[k] {
                ring[k] = 0;
                queue.push_back(k);
            }
        }
        while let Some(k) = queue.pop_front() {
            let r = ring[k] + 1;
            if r >= cap {
                continue;
            }
            let (x, y, z) = (
                k % dims[0],
                (k / dims[0]) % dims[1],
                k / (dims[0] * dims[1]),
            );
            for dz in -1i64..=1 {
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let (nx, ny, nz) = (x as i64 + dx, y as i64 + dy, z as i64 + dz);
                        if nx < 0
                            || ny < 0
                            || nz < 0
                            || nx >= dims[0] as i64
                            || ny >= dims[1] as i64
                            || nz >= dims[2] as i64
                        {
                            continue;
                        }
                        let j = nx as usize + dims[0] * (ny as usize + dims[1] * nz as usize);
                        if ring[j] > r {
                            ring[j] = r;
                            queue.push_back(j);
                        }
                    }
                }
            }
        }
        // Blocks: the cells with samples of each, and their sums.
        let block_dims = dims.map(|d| d.div_ceil(BLOCK));
        let nb = block_dims[0] * block_dims[1] * block_dims[2];
        let block_of = |k: usize| {
            let (x, y, z) = (
                k % dims[0],
                (k / dims[0]) % dims[1],
                k / (dims[0] * dims[1]),
            );
            x / BLOCK + block_dims[0] * (y / BLOCK + block_dims[1] * (z / BLOCK))
        };
        let occupied: Vec<usize> = (0..n).filter(|&k| start[k + 1] > start[k]).collect();
        let mut block_start = vec![0u32; nb + 1];
        for &k in &occupied {
            block_start[block_of(k) + 1] += 1;
        }
        for b in 0..nb {
            block_start[b + 1] += block_start[b];
        }
        let mut next = block_start.clone();
        let mut block_cells = vec![0u32; occupied.len()];
        for &k in &occupied {
            let b = block_of(k);
            block_cells[next[b] as usize] = k as u32;
            next[b] += 1;
        }
        let block_summary = (0..nb)
            .map(|b| {
                let cells = &block_cells[block_start[b] as usize..block_start[b + 1] as usize];
                let parts: Vec<Sample> = cells.iter().map(|&k| summary[k as usize]).collect();
                summarize(&parts)
            })
            .collect();
        let occupied_blocks = (0..nb)
            .filter(|&b| block_start[b + 1] > block_start[b])
            .map(|b| b as u32)
            .collect();
        Grid {
            lo,
            cell,
            dims,
            samples: sorted,
            start,
            ring,
            summary,
            block_dims,
            block_start,
            block_cells,
            block_summary,
            occupied_blocks,
        }
    }

    /// The cell coordinates of `p` (clamped into the grid).
    fn coords(&self, p: DVec3) -> [usize; 3] {
        cell_coords(self.lo, self.cell, self.dims, p)
    }

    fn index(&self, c: [usize; 3]) -> usize {
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    fn cell_of(&self, k: usize) -> [usize; 3] {
        let d = self.dims;
        [k % d[0], (k / d[0]) % d[1], k / (d[0] * d[1])]
    }

    /// Calls `f` with the index and coordinates of each block with samples that meets the cube
    /// of half-side `r` about `q`.
    fn blocks_around(&self, q: DVec3, r: f64, mut f: impl FnMut(usize, [usize; 3])) {
        let side = self.cell * BLOCK as f64;
        let lo = ((q - DVec3::splat(r) - self.lo) / side).floor().to_array();
        let hi = ((q + DVec3::splat(r) - self.lo) / side).floor().to_array();
        let d = self.block_dims;
        let clamp = |v: f64, k: usize| (v.max(0.0) as usize).min(d[k] - 1);
        for z in clamp(lo[2], 2)..=clamp(hi[2], 2) {
            for y in clamp(lo[1], 1)..=clamp(hi[1], 1) {
                for x in clamp(lo[0], 0)..=clamp(hi[0], 0) {
                    let b = x + d[0] * (y + d[1] * z);
                    if self.block_start[b + 1] > self.block_start[b] {
                        f(b, [x, y, z]);
                    }
                }
            }
        }
    }

    fn cell_samples(&self, k: usize) -> &[Sample] {
        &self.samples[self.start[k] as usize..self.start[k + 1] as usize]
    }

    fn block_cells(&self, b: usize) -> &[u32] {
        &self.block_cells[self.block_start[b] as usize..self.block_start[b + 1] as usize]
    }
}

/// The coordinates of the cell of side `cell` holding `p` in a grid from `lo` of `dims` cells,
/// clamped into the grid.
fn cell_coords(lo: DVec3, cell: f64, dims: [usize; 3], p: DVec3) -> [usize; 3] {
    let c = ((p - lo) / cell).floor().to_array();
    [0, 1, 2].map(|k| (c[k].max(0.0) as usize).min(dims[k] - 1))
}

/// The area-weighted centroid and the summed area vector of `parts` (an empty sum for none).
fn summarize(parts: &[Sample]) -> Sample {
    let (mut weight, mut point, mut area) = (0.0, DVec3::ZERO, DVec3::ZERO);
    for s in parts {
        let w = s.area.length();
        weight += w;
        point += w * s.point;
        area += s.area;
    }
    Sample {
        point: if weight > 0.0 { point / weight } else { point },
        area,
    }
}

/// The tests of one box point, over the grid.
struct Finder<'g> {
    grid: &'g Grid,
    tree: &'g KdTree,
    verdicts: &'g [Verdict],
    g: f64,
    l: f64,
    orientation: f64,
}

impl Finder<'_> {
    /// The gap points among `points`, in their order.
    fn gaps(&self, points: &[DVec3], stop: &(dyn Fn() -> bool + Sync)) -> Vec<[f64; 3]> {
        let mut hint = None;
        let mut found = Vec::new();
        for part in points.chunks(1000) {
            if stop() {
                break;
            }
            found.extend(
                part.iter()
                    .filter(|&&q| self.is_gap(q, &mut hint))
                    .map(|q| q.to_array()),
            );
        }
        found
    }

    /// Whether `q` is a gap point; `hint` is a sample near the point before, and becomes the
    /// nearest sample to `q` where it is found.
    fn is_gap(&self, q: DVec3, hint: &mut Option<DVec3>) -> bool {
        let verdict = self.verdicts[self.grid.index(self.grid.coords(q))];
        if verdict == Verdict::Inside {
            return false;
        }
        let Some(nearest) = self.nearest(q, hint) else {
            return false;
        };
        let d = (nearest - q).length();
        let toward = (nearest - q) / d;
        self.opposite_side(q, toward)
            && (verdict == Verdict::Outside || winding_outside(self.grid, self.orientation, q))
    }

    /// The nearest sample to `q` when it is between g and L away, else `None`.
    fn nearest(&self, q: DVec3, hint: &mut Option<DVec3>) -> Option<DVec3> {
        let grid = self.grid;
        let k = grid.index(grid.coords(q));
        if grid.ring[k].saturating_sub(1) as f64 * grid.cell > self.l {
            return None;
        }
        let (g2, l2) = (self.g * self.g, self.l * self.l);
        // A sample is an upper bound of the nearest distance.
        let mut start = l2;
        if let Some(h) = *hint {
            let d2 = (h - q).length_squared();
            if d2 < g2 {
                return None;
            }
            start = start.min(d2);
        }
        let (near, found) = self.tree.nearest(q, g2, start);
        if let Some(n) = near {
            *hint = Some(n);
        }
        match found {
            Found::Nearest => near.or(*hint).filter(|n| (*n - q).length_squared() <= l2),
            Found::TooNear => None,
        }
    }

    /// Whether some cell within L of `q` lies in the cone of directions opposite `toward`.
    fn opposite_side(&self, q: DVec3, toward: DVec3) -> bool {
        let grid = self.grid;
        let side = grid.cell * BLOCK as f64;
        // cos and sin of the cone's half-angle about -toward.
        let (cos_cone, sin_cone) = (-OPPOSITE, (1.0 - OPPOSITE * OPPOSITE).sqrt());
        let radius = 0.5 * side * 3f64.sqrt();
        let l2 = self.l * self.l;
        let mut found = false;
        grid.blocks_around(q, self.l, |b, [x, y, z]| {
            if found {
                return;
            }
            // The block's ball must reach into the cone within L.
            let centre = grid.lo + side * (DVec3::new(x as f64, y as f64, z as f64) + 0.5);
            let w = centre - q;
            let dw = w.length();
            if dw - radius > self.l {
                return;
            }
            if dw > radius {
                // The ball is seen within an angle b of its centre's direction (sin b =
                // radius / dw): it misses the cone when its centre is more than the cone's
                // half-angle plus b away from -toward.
                let (sin_b, cos_b) = (radius / dw, (1.0 - (radius / dw).powi(2)).sqrt());
                let cos_reach = cos_cone * cos_b - sin_cone * sin_b;
                let sin_reach = sin_cone * cos_b + cos_cone * sin_b;
                if sin_reach > 0.0 && w.dot(-toward) / dw < cos_reach {
                    return;
                }
            }
            found = grid.block_cells(b).iter().any(|&k| {
                let v = grid.summary[k as usize].point - q;
                let d2 = v.length_squared();
                d2 <= l2 && v.dot(toward) < OPPOSITE * d2.sqrt()
            });
        });
        found
    }
}

/// Where a cell lies. A cell with no sample in it or its 26 neighbours is one the surface
/// does not cross, so one winding number holds for all of it, and for every such cell it can
/// reach through such cells: one per connected part of them. Near the surface, each point gets
/// its own.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Verdict {
    Near,
    Outside,
    Inside,
}

/// Each cell's [`Verdict`]: the cells away from the surface in connected parts (across faces),
/// each part judged by the winding number at the centre of its first cell.
fn verdicts(grid: &Grid, orientation: f64) -> Vec<Verdict> {
    let n = grid.ring.len();
    let mut verdict = vec![Verdict::Near; n];
    let mut seen = vec![false; n];
    let mut stack = Vec::new();
    let d = grid.dims;
    for first in 0..n {
        if grid.ring[first] < 2 || seen[first] {
            continue;
        }
        let c = grid.cell_of(first);
        let centre =
            grid.lo + grid.cell * (DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64) + 0.5);
        let this = if winding_outside(grid, orientation, centre) {
            Verdict::Outside
        } else {
            Verdict::Inside
        };
        seen[first] = true;
        stack.push(first);
        while let Some(k) = stack.pop() {
            verdict[k] = this;
            let [x, y, z] = grid.cell_of(k);
            let mut visit = |j: usize| {
                if grid.ring[j] >= 2 && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(k - 1);
            }
            if x + 1 < d[0] {
                visit(k + 1);
            }
            if y > 0 {
                visit(k - d[0]);
            }
            if y + 1 < d[1] {
                visit(k + d[0]);
            }
            if z > 0 {
                visit(k - d[0] * d[1]);
            }
            if z + 1 < d[2] {
                visit(k + d[0] * d[1]);
            }
        }
    }
    verdict
}

/// Whether the model's winding number about `q` (with `orientation` +1 for outward normals)
/// is below one half: the samples of the cells within two of `q`'s one by one, the other cells
/// of the blocks around `q`'s by their sums, the far blocks by theirs.
fn winding_outside(grid: &Grid, orientation: f64, q: DVec3) -> bool {
    let c = grid.coords(q);
    let bq = c.map(|v| v / BLOCK);
    let dipole = |s: &Sample| {
        let r = s.point - q;
        let d2 = r.length_squared();
        s.area.dot(r) / (d2 * d2.sqrt())
    };
    let mut sum = 0.0;
    let bd = grid.block_dims;
    for &b in &grid.occupied_blocks {
        let b = b as usize;
        let (bx, by, bz) = (b % bd[0], (b / bd[0]) % bd[1], b / (bd[0] * bd[1]));
        let far = bx.abs_diff(bq[0]) > 1 || by.abs_diff(bq[1]) > 1 || bz.abs_diff(bq[2]) > 1;
        if far {
            sum += dipole(&grid.block_summary[b]);
            continue;
        }
        for &k in grid.block_cells(b) {
            let k = k as usize;
            let (x, y, z) = (
                k % grid.dims[0],
                (k / grid.dims[0]) % grid.dims[1],
                k / (grid.dims[0] * grid.dims[1]),
            );
            let near = x.abs_diff(c[0]) <= 2 && y.abs_diff(c[1]) <= 2 && z.abs_diff(c[2]) <= 2;
            if near {
                sum += grid.cell_samples(k).iter().map(dipole).sum::<f64>();
            } else {
                sum += dipole(&grid.summary[k]);
            }
        }
    }
    orientation * sum / (4.0 * std::f64::consts::PI) < 0.5
}

/// Points in a static k-d tree (split at the median of the widest axis, up to [`LEAF`] points
/// a leaf), for the nearest sample.
struct KdTree {
    points: Vec<DVec3>,
    nodes: Vec<Node>,
}

/// Points per leaf of the [`KdTree`].
const LEAF: usize = 8;

enum Node {
    Leaf { start: u32, end: u32 },
    Split { axis: u8, at: f64, right: u32 },
}

impl KdTree {
    fn new(mut points: Vec<DVec3>) -> KdTree {
        let mut nodes = Vec::with_capacity(2 * points.len() / LEAF + 1);
        let n = points.len();
        Self::build(&mut points, 0, n, &mut nodes);
        KdTree { points, nodes }
    }

    /// Builds the node of `points[start..end]` and those below it (the left child follows its
    /// parent); returns its index.
    fn build(points: &mut [DVec3], start: usize, end: usize, nodes: &mut Vec<Node>) -> usize {
        let me = nodes.len();
        if end - start <= LEAF {
            nodes.push(Node::Leaf {
                start: start as u32,
                end: end as u32,
            });
            return me;
        }
        let part = &mut points[start..end];
        let (lo, hi) = part.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        let extent = hi - lo;
        let axis = if extent.x >= extent.y && extent.x >= extent.z {
            0
        } else if extent.y >= extent.z {
            1
        } else {
            2
        };
        let mid = part.len() / 2;
        part.select_nth_unstable_by(mid, |a, b| a[axis].total_cmp(&b[axis]));
        let at = part[mid][axis];
        nodes.push(Node::Split {
            axis: axis as u8,
            at,
            right: 0,
        });
        Self::build(points, start, start + mid, nodes);
        let right = Self::build(points, start + mid, end, nodes);
        if let Node::Split { right: r, .. } = &mut nodes[me] {
            *r = right as u32;
        }
        me
    }

    /// The nearest point to `q` within squared distance `bound` (a point at `bound` is
    /// known), and how the search ended: it stops at the first point nearer than `g2`
    /// ([`Found::TooNear`], with that point). With [`Found::Nearest`] and no point, the known
    /// one is the nearest.
    fn nearest(&self, q: DVec3, g2: f64, bound: f64) -> (Option<DVec3>, Found) {
        let mut best = bound;
        let mut found = None;
        // (node, squared distance of q to the node's side of the split, a lower bound).
        let mut stack: Vec<(usize, f64)> = Vec::with_capacity(64);
        stack.push((0, 0.0));
        while let Some((node, bound)) = stack.pop() {
            if bound > best {
                continue;
            }
            match self.nodes[node] {
                Node::Leaf { start, end } => {
                    for p in &self.points[start as usize..end as usize] {
                        let d2 = (*p - q).length_squared();
                        if d2 < g2 {
                            return (Some(*p), Found::TooNear);
                        }
                        if d2 < best {
                            best = d2;
                            found = Some(*p);
                        }
                    }
                }
                Node::Split { axis, at, right } => {
                    let delta = q[axis as usize] - at;
                    let (near, far) = if delta < 0.0 {
                        (node + 1, right as usize)
                    } else {
                        (right as usize, node + 1)
                    };
                    stack.push((far, bound.max(delta * delta)));
                    stack.push((near, bound));
                }
            }
        }
        (found, Found::Nearest)
    }
}

/// How a [`KdTree::nearest`] search ended.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Found {
    /// The nearest was found (or is the known point).
    Nearest,
    /// A point nearer than g.
    TooNear,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::cuboid;

    /// Two unit cubes side by side along x with a slot of `width` between them, as one mesh.
    fn two_cubes(width: f64) -> Mesh {
        let a = cuboid([0.0; 3], [1.0; 3]);
        let b = cuboid([1.0 + width, 0.0, 0.0], [2.0 + width, 1.0, 1.0]);
        let n = a.positions().len() as u32;
        let mut positions = a.positions().to_vec();
        positions.extend_from_slice(b.positions());
        let mut triangles = a.triangles().to_vec();
        triangles.extend(b.triangles().iter().map(|t| t.map(|i| i + n)));
        Mesh::new(positions, triangles).unwrap()
    }

    #[test]
    fn a_convex_model_has_no_gap() {
        let cube = cuboid([0.0; 3], [1.0, 2.0, 3.0]);
        let gaps = gap_points(&cube, &GapParams::default(), 1);
        assert!(gaps.points.is_empty(), "{} gap points", gaps.points.len());
        assert_eq!(gaps.bridged(&cube), None);
    }

    #[test]
    fn the_slot_between_two_cubes_is_the_gap_and_a_box_around_both_bridges_it() {
        // Diagonal sqrt(2.1^2 + 2) = 2.53: g = 0.038, L = 0.2; the slot is 0.1 wide, so its
        // middle is 0.05 from both cubes. The sampled distance is within 15% of g.
        let model = two_cubes(0.1);
        let gaps = gap_points(&model, &GapParams::default(), 2);
        assert!(gaps.points.len() > 20, "{} gap points", gaps.points.len());
        let g = 0.015 * (2.1f64.powi(2) + 2.0).sqrt();
        for q in &gaps.points {
            assert!(
                q[0] > 1.0 + 0.85 * g && q[0] < 1.1 - 0.85 * g,
                "gap point {q:?} is not in the slot's middle"
            );
        }
        // The same points on one thread and on two.
        assert_eq!(
            gaps.points,
            gap_points(&model, &GapParams::default(), 1).points
        );
        let around = cuboid([-0.1; 3], [2.2, 1.1, 1.1]);
        assert_eq!(gaps.bridged(&around), Some(1.0));
        let one = cuboid([-0.1; 3], [1.02, 1.1, 1.1]);
        assert_eq!(gaps.bridged(&one), Some(0.0));
    }

    #[test]
    fn a_slot_narrower_than_twice_g_has_no_gap_point() {
        let model = two_cubes(0.06);
        let gaps = gap_points(&model, &GapParams::default(), 1);
        assert!(gaps.points.is_empty(), "{} gap points", gaps.points.len());
    }

    #[test]
    fn the_winding_number_of_a_cube_is_one_inside_and_zero_outside() {
        let cube = cuboid([0.0; 3], [1.0; 3]);
        let p = cube.positions();
        let t: Vec<[DVec3; 3]> = cube
            .triangles()
            .iter()
            .map(|t| t.map(|i| DVec3::from_array(p[i as usize])))
            .collect();
        assert!((winding_number(&t, DVec3::splat(0.3)) - 1.0).abs() < 1e-12);
        assert!(winding_number(&t, DVec3::splat(1.3)).abs() < 1e-12);
    }

    #[test]
    fn bad_gap_sizes_are_refused() {
        for (g, l) in [(0.0, 0.08), (0.1, 0.08), (0.01, 1.5), (f64::NAN, 0.08)] {
            let p = GapParams {
                min_gap_of_diagonal: g,
                reach_of_diagonal: l,
            };
            assert!(p.validate().is_err(), "{g} {l}");
        }
        assert!(GapParams::default().validate().is_ok());
    }
}
