//! The OBB tree: PCA boxes split by the improved slicing rule until the termination condition
//! holds (paper 2.2, 2.3, 3.1).
//!
//! A node owns solid voxels (feature and inner) and mesh vertices. Its box is fitted to the
//! node's share of the point set P by PCA, but its extents cover the whole cubes of every voxel it
//! owns, so the union of the leaves covers every feature voxel and hence the whole surface.

use crate::obb::{principal_axes, AxisBounds, Obb};
use crate::voxel::{VoxelKind, Voxels};
use glam::DVec3;
use serde::Serialize;
use thiserror::Error;

/// Which rule splits a box (paper 2.2 and 3.2, Fig. 9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SplitRule {
    /// The paper's rule: split where the minimum cross-section area jumps the most.
    Improved,
    /// Gottschalk et al. 1996: split the longest axis at the barycentre of the points.
    Original,
}

/// Parameters of the OBB tree (paper 2, 2.2, 2.3, 3.1).
#[derive(Debug, Clone, PartialEq)]
pub struct TreeParams {
    /// Splitting rule. Default `Improved` (2.2).
    pub split_rule: SplitRule,
    /// Stop splitting when `T1 = min f / max f > eta` (and `T2 > varsigma`). Range (0, 1].
    /// Default 0.75 (2.3, 3.5).
    pub eta: f64,
    /// Stop splitting when `T2 = l_min / l_max > varsigma` (and `T1 > eta`). Range (0, 1].
    /// Default 0.5 (2.3, 3.5).
    pub varsigma: f64,
    /// Factor by which every leaf box is grown about its centre. Range >= 1. Default 1.1 (2).
    pub enlarge: f64,
    /// Smallest jump of the smoothed area function, as a fraction of its maximum, that counts
    /// as a shape change; smaller dips are voxel noise. Range [0, 1). Default 0.1 (our addition:
    /// the paper gives no threshold).
    pub min_jump: f64,
    /// Two PCA variances closer than this fraction of the larger are taken as equal, and the
    /// parent's axes are kept (3.1). Range [0, 1). Default 0.05.
    pub equal_variance: f64,
    /// Guard: a node with fewer voxels than this is not split. Default 8.
    pub min_voxels: usize,
    /// Guard: a node holding less than this fraction of the model's solid voxels is not split,
    /// so the guard does not depend on the resolution. Range [0, 1). Default 0.03 (measured:
    /// against 0.01, a third fewer boxes and cage vertices for a 3% looser volume ratio).
    pub min_share: f64,
    /// Guard: a node under `min_share` is still split while its voxels fill less than this
    /// fraction of its box (a thin curled part in a large box), down to `min_voxels`.
    /// Range [0, 1]. Default 0.2 (measured over the catalogue: the octopus volume ratio halves,
    /// 13.9 to 6.9, for a tenth more boxes overall).
    pub min_fill: f64,
    /// A box whose voxels fill less than this fraction of it is split even when T1 and T2
    /// pass (a part and a far-off limb in one mostly empty box). Range [0, 1]. Default 0.15
    /// (our addition; measured on the catalogue: the horse at (0.75, 0.3) goes from a volume
    /// ratio of 3.47 to 2.41, for 0.6% more cage vertices over all models).
    pub min_stop_fill: f64,
    /// Guard: a node whose longest edge is below this fraction of the root box's longest edge
    /// is not split. Range [0, 1). Default 0.
    pub min_length: f64,
    /// Guard: nodes at this depth are not split (root depth 0). Default 12.
    pub max_depth: usize,
    /// Guard: no more than this many leaves. Default 256.
    pub max_leaves: usize,
}

impl Default for TreeParams {
    fn default() -> Self {
        TreeParams {
            split_rule: SplitRule::Improved,
            eta: 0.75,
            varsigma: 0.5,
            enlarge: 1.1,
            min_jump: 0.1,
            equal_variance: 0.05,
            min_voxels: 8,
            min_share: 0.03,
            min_length: 0.0,
            min_fill: 0.2,
            min_stop_fill: 0.15,
            max_depth: 12,
            max_leaves: 256,
        }
    }
}

/// Bad tree parameters.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum TreeError {
    #[error("invalid {name} {value}: expected a value in {range}")]
    BadParam {
        name: &'static str,
        value: f64,
        range: &'static str,
    },
    #[error("the model has no solid voxels")]
    NoVoxels,
}

/// One node of the tree; leaves carry the boxes that go into the union.
#[derive(Debug, Clone, Serialize)]
pub struct TreeNode {
    /// Node id (index in `ObbTree::nodes`).
    pub id: usize,
    pub parent: Option<usize>,
    pub depth: usize,
    /// Tight box (not yet enlarged), axes sorted longest first.
    pub obb: Obb,
    /// Children ids, empty for a leaf.
    pub children: Vec<usize>,
    /// Number of voxels and of mesh vertices owned.
    pub voxels: usize,
    pub vertices: usize,
    /// Termination measures of this node (2.3).
    pub t1: f64,
    pub t2: f64,
    /// How the node was split, or why it was not.
    pub outcome: Outcome,
}

/// What happened to a node.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Outcome {
    /// Split at `position` along local axis `axis` by the improved rule (jump found).
    SplitAtJump {
        axis: usize,
        position: f64,
        jump: f64,
    },
    /// Split at the barycentre along local axis 0 (the original rule, or the fallback).
    SplitAtBarycentre { position: f64 },
    /// Termination condition met: `T1 > eta` and `T2 > varsigma`.
    Terminated,
    /// A guard stopped the splitting.
    Guard { guard: Guard },
}

/// The guards against endless splitting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Guard {
    MinVoxels,
    MinLength,
    MaxDepth,
    MaxLeaves,
    /// No plane splits the node into two non-empty parts.
    Unsplittable,
}

/// The OBB tree.
#[derive(Debug, Clone, Serialize)]
pub struct ObbTree {
    pub nodes: Vec<TreeNode>,
    /// Leaf ids, in the order their boxes are handed on.
    pub leaves: Vec<usize>,
    /// The enlarged leaf boxes, one per entry of `leaves`.
    pub boxes: Vec<Obb>,
    /// The voxels (linear grid indices) each leaf owns, one list per entry of `leaves`.
    #[serde(skip)]
    pub leaf_cells: Vec<Vec<u32>>,
}

impl ObbTree {
    /// How many nodes a guard stopped, per guard.
    pub fn guard_counts(&self) -> Vec<(Guard, usize)> {
        let mut counts: Vec<(Guard, usize)> = Vec::new();
        for node in &self.nodes {
            if let Outcome::Guard { guard } = node.outcome {
                match counts.iter_mut().find(|(g, _)| *g == guard) {
                    Some((_, n)) => *n += 1,
                    None => counts.push((guard, 1)),
                }
            }
        }
        counts
    }
}

fn check(name: &'static str, value: f64, ok: bool, range: &'static str) -> Result<(), TreeError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(TreeError::BadParam { name, value, range })
    }
}

impl TreeParams {
    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<(), TreeError> {
        check("eta", self.eta, self.eta > 0.0 && self.eta <= 1.0, "(0, 1]")?;
        check(
            "varsigma",
            self.varsigma,
            self.varsigma > 0.0 && self.varsigma <= 1.0,
            "(0, 1]",
        )?;
        check(
            "enlarge",
            self.enlarge,
            self.enlarge >= 1.0 && self.enlarge <= 10.0,
            "[1, 10]",
        )?;
        check(
            "min_jump",
            self.min_jump,
            (0.0..1.0).contains(&self.min_jump),
            "[0, 1)",
        )?;
        check(
            "min_share",
            self.min_share,
            (0.0..1.0).contains(&self.min_share),
            "[0, 1)",
        )?;
        check(
            "min_fill",
            self.min_fill,
            (0.0..=1.0).contains(&self.min_fill),
            "[0, 1]",
        )?;
        check(
            "min_stop_fill",
            self.min_stop_fill,
            (0.0..=1.0).contains(&self.min_stop_fill),
            "[0, 1]",
        )?;
        check(
            "min_length",
            self.min_length,
            (0.0..1.0).contains(&self.min_length),
            "[0, 1)",
        )?;
        check(
            "equal_variance",
            self.equal_variance,
            (0.0..1.0).contains(&self.equal_variance),
            "[0, 1)",
        )?;
        Ok(())
    }
}

/// Builds the OBB tree of the voxelized model (Alg. 1, lines 2-8).
pub fn build_tree(
    voxels: &Voxels,
    vertices: &[DVec3],
    params: &TreeParams,
) -> Result<ObbTree, TreeError> {
    params.validate()?;
    let ctx = Context::new(voxels, vertices);
    let all_cells = voxels.solid_cells();
    if all_cells.is_empty() {
        return Err(TreeError::NoVoxels);
    }
    let all_vertices: Vec<u32> = (0..vertices.len() as u32).collect();
    let cell_volume = voxels.size.powi(3);
    let fill = |obb: &Obb, cells: usize| cells as f64 * cell_volume / obb.volume();
    let min_voxels = params
        .min_voxels
        .max((params.min_share * all_cells.len() as f64).ceil() as usize);
    let mut nodes: Vec<TreeNode> = Vec::new();
    // Longest edge of the root box, the scale of `min_length` (set when the root is fitted).
    let mut root_length = 0.0;
    // Stack entries: (cells, vertices, parent id, parent axes).
    let mut stack = vec![(all_cells, all_vertices, None::<usize>, voxels.axes)];
    let mut open_leaves = 1usize; // nodes on the stack count as future leaves
    let mut scratch = Scratch::new(voxels.kinds.len());
    let mut leaf_cells: Vec<(usize, Vec<u32>)> = Vec::new();
    while let Some((cells, verts, parent, parent_axes)) = stack.pop() {
        let depth = parent.map_or(0, |p| nodes[p].depth + 1);
        let obb = ctx.fit(&cells, &verts, parent_axes, params.equal_variance);
        if parent.is_none() {
            root_length = obb.hi[0] - obb.lo[0];
        }
        let sections: Vec<Vec<f64>> = (0..3)
            .map(|axis| ctx.sections(&cells, &obb, axis, &mut scratch))
            .collect();
        let smooth: Vec<Vec<f64>> = sections.iter().map(|f| bspline_smooth(f)).collect();
        // A narrowing counts, for T1 and for the split, only where a cut would leave enough
        // voxels on both sides; small nodes, split only because they fill their box poorly
        // (see `min_fill`), may cut off small parts, down to the absolute minimum.
        let side_min = if cells.len() >= 2 * min_voxels {
            min_voxels
        } else {
            params.min_voxels
        }
        .max(1);
        let cuttable: Vec<Vec<bool>> = (0..3)
            .map(|axis| {
                let below = ctx.below_counts(&cells, &obb, axis);
                below
                    .iter()
                    .map(|&n| n >= side_min && cells.len() - n >= side_min)
                    .collect()
            })
            .collect();
        // T1 looks along all three axes: the gap between two legs shows only across them, not
        // along the legs (where the smallest part is one leg all the way).
        let t1 = smooth
            .iter()
            .zip(&cuttable)
            .map(|(g, ok)| narrowing_ratio(g, 0.0, ok))
            .fold(1.0, f64::min);
        let t2 = (obb.hi[2] - obb.lo[2]) / (obb.hi[0] - obb.lo[0]);
        let id = nodes.len();
        let mut node = TreeNode {
            id,
            parent,
            depth,
            obb,
            children: Vec::new(),
            voxels: cells.len(),
            vertices: verts.len(),
            t1,
            t2,
            outcome: Outcome::Terminated,
        };
        if let Some(p) = parent {
            nodes[p].children.push(id);
        }
        let stop = if t1 > params.eta
            && t2 > params.varsigma
            && fill(&obb, cells.len()) >= params.min_stop_fill
        {
            Some(Outcome::Terminated)
        } else if cells.len() < params.min_voxels
            || (cells.len() < min_voxels && fill(&obb, cells.len()) > params.min_fill)
        {
            Some(Outcome::Guard {
                guard: Guard::MinVoxels,
            })
        } else if obb.hi[0] - obb.lo[0] < params.min_length * root_length {
            Some(Outcome::Guard {
                guard: Guard::MinLength,
            })
        } else if depth >= params.max_depth {
            Some(Outcome::Guard {
                guard: Guard::MaxDepth,
            })
        } else if open_leaves + 1 > params.max_leaves {
            Some(Outcome::Guard {
                guard: Guard::MaxLeaves,
            })
        } else {
            None
        };
        if let Some(outcome) = stop {
            node.outcome = outcome;
            nodes.push(node);
            leaf_cells.push((id, cells));
            continue;
        }
        let split = choose_split(&ctx, &cells, &verts, &obb, &smooth, &cuttable, params);
        match split {
            None => {
                node.outcome = Outcome::Guard {
                    guard: Guard::Unsplittable,
                };
                nodes.push(node);
                leaf_cells.push((id, cells));
            }
            Some((outcome, axis, position)) => {
                node.outcome = outcome;
                let (lo, hi) = ctx.partition(&cells, &verts, &obb, axis, position);
                nodes.push(node);
                open_leaves += 1;
                // Push the upper half first so the lower half is popped (and numbered) first.
                stack.push((hi.0, hi.1, Some(id), obb.axes));
                stack.push((lo.0, lo.1, Some(id), obb.axes));
            }
        }
    }
    leaf_cells.sort_by_key(|(id, _)| *id);
    let (leaves, leaf_cells): (Vec<usize>, Vec<Vec<u32>>) = leaf_cells.into_iter().unzip();
    let boxes = leaves
        .iter()
        .map(|&l| nodes[l].obb.scaled(params.enlarge))
        .collect();
    Ok(ObbTree {
        nodes,
        leaves,
        boxes,
        leaf_cells,
    })
}

/// Picks the split of a node: (outcome, local axis, position along it relative to the centre).
/// A split at a jump is taken only at samples marked `cuttable` (enough voxels on each side): a
/// jump next to the end of the box would cut off a sliver that the guards then stop.
fn choose_split(
    ctx: &Context,
    cells: &[u32],
    verts: &[u32],
    obb: &Obb,
    smooth: &[Vec<f64>],
    cuttable: &[Vec<bool>],
    params: &TreeParams,
) -> Option<(Outcome, usize, f64)> {
    if params.split_rule == SplitRule::Improved {
        for (axis, g) in smooth.iter().enumerate() {
            if let Some((sample, jump)) = biggest_jump(g, params.min_jump, &cuttable[axis]) {
                // The sample plane runs through a layer of voxel centres, so which side each
                // cell of the layer falls on would be decided by rounding, differently for a
                // rotated copy of the model. Cut half a voxel over, on the side of the smaller
                // neighbouring sample: a voxel face, and the same one in any pose.
                let (before, after) = (
                    g[sample.saturating_sub(1)],
                    g[(sample + 1).min(g.len() - 1)],
                );
                let half = 0.5 * ctx.voxels.size;
                let position = ctx.sample_position(obb, axis, sample)
                    + if after < before { half } else { -half };
                if ctx.splits(cells, obb, axis, position) {
                    return Some((
                        Outcome::SplitAtJump {
                            axis,
                            position,
                            jump,
                        },
                        axis,
                        position,
                    ));
                }
            }
        }
    }
    let position = ctx.barycentre(cells, verts, obb, 0);
    if ctx.splits(cells, obb, 0, position) {
        return Some((Outcome::SplitAtBarycentre { position }, 0, position));
    }
    // The barycentre can sit at a plane that leaves one side empty (a single slab of cells):
    // the middle of the box is the last resort.
    ctx.splits(cells, obb, 0, 0.0)
        .then_some((Outcome::SplitAtBarycentre { position: 0.0 }, 0, 0.0))
}

/// T1 of 2.3 for one axis: `min f / max f`, where the minimum is taken over the interior local
/// minima of `f` whose jump passes `min_jump` (the narrowings), and 1 when there is none.
///
/// The tree passes `min_jump = 0`: every dip counts. Counting only the dips the slicing rule
/// splits at (`min_jump = 0.1`) was measured: homer drops from 21 boxes to 10, but its arms and
/// head then share one box and the volume ratio goes from 2.9 to 4.1.
///
/// Taken over all samples, `min f` is near zero at the rounded ends of almost every part, so
/// T1 would never pass `eta` and every box would split until a guard stops it. The paper says
/// T1 "will be closer to 1 if the mesh is smoother": a part without a narrowing is smooth in
/// this sense, however it tapers at its ends; a long smooth part is still split by T2.
pub fn narrowing_ratio(g: &[f64], min_jump: f64, cuttable: &[bool]) -> f64 {
    let max = g.iter().cloned().fold(0.0, f64::max);
    if max <= 0.0 {
        return 1.0;
    }
    interior_minima(g)
        .iter()
        .filter(|m| m.2 > min_jump * max && cuttable[m.0])
        .map(|m| m.1 / max)
        .fold(1.0, f64::min)
}

/// Smooths samples with a uniform cubic B-spline that has the samples as control points, and
/// evaluates it at the knots: `(f[j-1] + 4 f[j] + f[j+1]) / 6`, ends clamped (2.2, Fig. 4c).
/// The B-spline approximates rather than interpolates, which is what removes voxel noise.
pub fn bspline_smooth(f: &[f64]) -> Vec<f64> {
    let n = f.len();
    (0..n)
        .map(|j| {
            let a = f[j.saturating_sub(1)];
            let c = f[(j + 1).min(n - 1)];
            (a + 4.0 * f[j] + c) / 6.0
        })
        .collect()
}

/// The interior local minimum with the biggest jump, as (sample index, jump).
///
/// Extrema are taken on runs of equal values, so plateaus count once and minima and maxima
/// interlace. The jump at a minimum is measured against the lower of the two highest maxima on
/// either side of it: a part boundary is a narrowing with a larger part on each side, and the
/// lower side bounds how deep the narrowing really is. (With the nearer maximum only, a small
/// ripple next to a minimum would hide a deep dip.) Minima at the ends of the axis are tapers,
/// not narrowings, and are not split at. Jumps below `min_jump * max` are ignored as noise.
pub fn biggest_jump(g: &[f64], min_jump: f64, cuttable: &[bool]) -> Option<(usize, f64)> {
    let max = g.iter().cloned().fold(0.0, f64::max);
    interior_minima(g)
        .into_iter()
        .filter(|m| m.2 > min_jump * max && cuttable[m.0])
        .fold(None, |best: Option<(usize, f64)>, m| match best {
            Some((_, b)) if b >= m.2 => best,
            _ => Some((m.0, m.2)),
        })
}

/// Interior local minima of `g` as (sample index, value, jump), in order along the axis. A
/// plateau counts once (at its middle), so minima and maxima interlace.
fn interior_minima(g: &[f64]) -> Vec<(usize, f64, f64)> {
    // Runs of equal values: (first index, last index, value).
    let mut runs: Vec<(usize, usize, f64)> = Vec::new();
    for (i, &v) in g.iter().enumerate() {
        match runs.last_mut() {
            Some(r) if r.2 == v => r.1 = i,
            _ => runs.push((i, i, v)),
        }
    }
    let mut minima = Vec::new();
    for r in 1..runs.len().saturating_sub(1) {
        let v = runs[r].2;
        if runs[r - 1].2 > v && runs[r + 1].2 > v {
            let left = runs[..r].iter().map(|x| x.2).fold(0.0, f64::max);
            let right = runs[r + 1..].iter().map(|x| x.2).fold(0.0, f64::max);
            minima.push(((runs[r].0 + runs[r].1) / 2, v, left.min(right) - v));
        }
    }
    minima
}

/// Reusable marks over the grid, so the cross-section search allocates nothing per plane.
struct Scratch {
    stamp: Vec<u32>,
    visited: Vec<u32>,
    token: u32,
}

impl Scratch {
    fn new(cells: usize) -> Scratch {
        Scratch {
            stamp: vec![0; cells],
            visited: vec![0; cells],
            token: 0,
        }
    }

    fn next_token(&mut self) -> u32 {
        if self.token == u32::MAX {
            self.stamp.fill(0);
            self.visited.fill(0);
            self.token = 0;
        }
        self.token += 1;
        self.token
    }
}

struct Context<'a> {
    voxels: &'a Voxels,
    vertices: &'a [DVec3],
}

impl<'a> Context<'a> {
    fn new(voxels: &'a Voxels, vertices: &'a [DVec3]) -> Context<'a> {
        Context { voxels, vertices }
    }

    fn center(&self, cell: u32) -> DVec3 {
        self.voxels.center(self.voxels.cell(cell as usize))
    }

    /// Box of a node: PCA axes of its points (vertices and inner-voxel centres), or the parent's
    /// axes where they give a smaller box or the variances are near equal (2.1, 3.1); extents
    /// cover every owned voxel cube and vertex.
    fn fit(
        &self,
        cells: &[u32],
        verts: &[u32],
        parent_axes: [DVec3; 3],
        equal_variance: f64,
    ) -> Obb {
        let inner = cells
            .iter()
            .filter(|&&c| self.voxels.kinds[c as usize] == VoxelKind::Inner);
        let points = verts
            .iter()
            .map(|&v| self.vertices[v as usize])
            .chain(inner.map(|&c| self.center(c)));
        let pca = principal_axes(points.clone()).map(|p| {
            snap_to_parent(
                keep_parent_axes(p.axes, p.variances, parent_axes, equal_variance),
                parent_axes,
            )
        });
        let candidates = pca.into_iter().chain(std::iter::once(parent_axes));
        let bounded = candidates.map(|axes| {
            let mut b = AxisBounds::new(axes);
            let half = DVec3::new(
                self.voxels.half_projection(axes[0]),
                self.voxels.half_projection(axes[1]),
                self.voxels.half_projection(axes[2]),
            );
            for &c in cells {
                b.add_cube(self.center(c), half);
            }
            for &v in verts {
                b.add_point(self.vertices[v as usize]);
            }
            b.to_obb().expect("a node owns at least one voxel")
        });
        bounded
            .min_by(|a, b| a.volume().total_cmp(&b.volume()))
            .expect("the parent axes are a candidate")
            .sorted_longest_first()
    }

    /// Position of plane `j` along local axis `axis`, relative to the box centre.
    fn sample_position(&self, obb: &Obb, axis: usize, j: usize) -> f64 {
        -0.5 * (obb.hi[axis] - obb.lo[axis]) + (j as f64 + 0.5) * self.voxels.size
    }

    fn sample_count(&self, obb: &Obb, axis: usize) -> usize {
        (((obb.hi[axis] - obb.lo[axis]) / self.voxels.size).floor() as usize).max(1)
    }

    /// The minimum cross-section function f along `axis` (2.2): for each plane at voxel spacing,
    /// the voxel count of the smallest face-connected part of the owned voxels it crosses.
    fn sections(&self, cells: &[u32], obb: &Obb, axis: usize, scratch: &mut Scratch) -> Vec<f64> {
        let a = obb.axes[axis];
        let n = self.sample_count(obb, axis);
        let r = self.voxels.half_projection(a);
        let s = self.voxels.size;
        let mut planes: Vec<Vec<u32>> = vec![Vec::new(); n];
        for &c in cells {
            let t = self.center(c).dot(a) - obb.lo[axis];
            let first = ((t - r) / s - 0.5).ceil().max(0.0) as usize;
            let last = ((t + r) / s - 0.5).floor();
            if last < 0.0 {
                continue;
            }
            for j in first..=(last as usize).min(n - 1) {
                planes[j].push(c);
            }
        }
        planes
            .iter()
            .map(|members| self.smallest_part(members, scratch) as f64)
            .collect()
    }

    /// Size of the smallest face-connected component of `members`.
    fn smallest_part(&self, members: &[u32], scratch: &mut Scratch) -> usize {
        if members.is_empty() {
            return 0;
        }
        let token = scratch.next_token();
        for &m in members {
            scratch.stamp[m as usize] = token;
        }
        let dims = self.voxels.dims;
        let strides = [1usize, dims[0], dims[0] * dims[1]];
        let mut smallest = usize::MAX;
        let mut queue: Vec<usize> = Vec::new();
        for &m in members {
            if scratch.visited[m as usize] == token {
                continue;
            }
            scratch.visited[m as usize] = token;
            queue.clear();
            queue.push(m as usize);
            let mut size = 0;
            while let Some(i) = queue.pop() {
                size += 1;
                let cell = self.voxels.cell(i);
                for k in 0..3 {
                    if cell[k] > 0 {
                        let nb = i - strides[k];
                        if scratch.stamp[nb] == token && scratch.visited[nb] != token {
                            scratch.visited[nb] = token;
                            queue.push(nb);
                        }
                    }
                    if cell[k] + 1 < dims[k] {
                        let nb = i + strides[k];
                        if scratch.stamp[nb] == token && scratch.visited[nb] != token {
                            scratch.visited[nb] = token;
                            queue.push(nb);
                        }
                    }
                }
            }
            smallest = smallest.min(size);
        }
        smallest
    }

    /// Coordinate of the barycentre of the node's points along local `axis`, relative to the centre.
    fn barycentre(&self, cells: &[u32], verts: &[u32], obb: &Obb, axis: usize) -> f64 {
        let inner = cells
            .iter()
            .filter(|&&c| self.voxels.kinds[c as usize] == VoxelKind::Inner);
        let points: Vec<DVec3> = verts
            .iter()
            .map(|&v| self.vertices[v as usize])
            .chain(inner.map(|&c| self.center(c)))
            .collect();
        if points.is_empty() {
            return 0.0;
        }
        let mean = points.iter().fold(DVec3::ZERO, |s, &p| s + p) / points.len() as f64;
        obb.local(mean, axis)
    }

    fn side(&self, p: DVec3, obb: &Obb, axis: usize, position: f64) -> bool {
        obb.local(p, axis) >= position
    }

    /// True when the plane leaves voxels on both sides.
    /// For each sample plane `k` along `axis`, the number of cells whose centre lies below it
    /// (the lower side of a split there, as `partition` makes it).
    fn below_counts(&self, cells: &[u32], obb: &Obb, axis: usize) -> Vec<usize> {
        let n = self.sample_count(obb, axis);
        let s = self.voxels.size;
        let mut first_plane_above = vec![0usize; n + 1];
        for &c in cells {
            // Plane k at (k + 0.5) s is above the centre t when k > t / s - 0.5.
            let t = self.center(c).dot(obb.axes[axis]) - obb.lo[axis];
            let k = ((t / s - 0.5).floor() + 1.0).clamp(0.0, n as f64) as usize;
            first_plane_above[k] += 1;
        }
        first_plane_above[..n]
            .iter()
            .scan(0, |sum, &x| {
                *sum += x;
                Some(*sum)
            })
            .collect()
    }

    /// True when the plane leaves cells on both sides.
    fn splits(&self, cells: &[u32], obb: &Obb, axis: usize, position: f64) -> bool {
        let upper = cells
            .iter()
            .filter(|&&c| self.side(self.center(c), obb, axis, position))
            .count();
        upper > 0 && upper < cells.len()
    }

    #[allow(clippy::type_complexity)]
    fn partition(
        &self,
        cells: &[u32],
        verts: &[u32],
        obb: &Obb,
        axis: usize,
        position: f64,
    ) -> ((Vec<u32>, Vec<u32>), (Vec<u32>, Vec<u32>)) {
        let (hi_c, lo_c): (Vec<u32>, Vec<u32>) = cells
            .iter()
            .partition(|&&c| self.side(self.center(c), obb, axis, position));
        let (hi_v, lo_v): (Vec<u32>, Vec<u32>) = verts
            .iter()
            .partition(|&&v| self.side(self.vertices[v as usize], obb, axis, position));
        ((lo_c, lo_v), (hi_c, hi_v))
    }
}

/// Returns the parent's axes (permuted and negated, both exact) when `axes` are the same frame up
/// to rounding, else `axes`. Frames a hair apart give box faces a hair apart, whose exact union
/// has sliver facets that self-intersect once rounded to double; one shared frame gives exactly
/// parallel faces instead.
fn snap_to_parent(axes: [DVec3; 3], parent: [DVec3; 3]) -> [DVec3; 3] {
    const COS_TOLERANCE: f64 = 1.0 - 1e-12; // about 1.4e-6 rad
    let mut snapped = axes;
    for (k, a) in axes.iter().enumerate() {
        match parent.iter().find(|p| p.dot(*a).abs() >= COS_TOLERANCE) {
            Some(p) => snapped[k] = if p.dot(*a) > 0.0 { *p } else { -*p },
            None => return axes,
        }
    }
    snapped
}

/// Replaces PCA axes that are not well defined by the parent's (3.1): all three variances equal
/// (a sphere) keeps the parent frame; two equal (a cylinder) keeps the distinct axis and takes the
/// parent axis closest to the degenerate plane for the others.
fn keep_parent_axes(axes: [DVec3; 3], var: [f64; 3], parent: [DVec3; 3], tol: f64) -> [DVec3; 3] {
    let close = |a: f64, b: f64| (a - b).abs() <= tol * a.max(b);
    let (e01, e12) = (close(var[0], var[1]), close(var[1], var[2]));
    let distinct = match (e01, e12) {
        (true, true) => return parent,
        (false, false) => return axes,
        (true, false) => axes[2],
        (false, true) => axes[0],
    };
    // The parent axis most perpendicular to the distinct one, projected into its normal plane.
    let p = parent
        .iter()
        .min_by(|a, b| a.dot(distinct).abs().total_cmp(&b.dot(distinct).abs()))
        .expect("three axes");
    let u = (*p - distinct * p.dot(distinct)).normalize();
    let w = distinct.cross(u);
    if e01 {
        [u, w, distinct]
    } else {
        [distinct, u, w]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dip_between_two_humps_is_the_biggest_jump() {
        let g = [1.0, 5.0, 5.0, 2.0, 4.0, 4.0, 1.0];
        assert_eq!(biggest_jump(&g, 0.1, &[true; 7]), Some((3, 2.0)));
    }

    #[test]
    fn monotone_and_end_minima_give_no_jump() {
        assert_eq!(biggest_jump(&[1.0, 2.0, 3.0, 4.0], 0.0, &[true; 4]), None);
        assert_eq!(
            biggest_jump(&[4.0, 3.0, 5.0, 5.0, 5.0], 0.5, &[true; 5]),
            None,
            "a 1/5 dip is below 0.5 * max"
        );
    }

    #[test]
    fn t1_sees_narrowings_not_tapers() {
        assert_eq!(
            narrowing_ratio(&[0.5, 2.0, 4.0, 2.0, 0.5], 0.1, &[true; 5]),
            1.0,
            "a blob tapering at both ends"
        );
        assert_eq!(
            narrowing_ratio(&[1.0, 4.0, 1.0, 4.0, 1.0], 0.1, &[true; 5]),
            0.25,
            "a neck at a quarter of the max"
        );
        assert_eq!(narrowing_ratio(&[0.0, 0.0], 0.1, &[true; 2]), 1.0);
        assert_eq!(
            narrowing_ratio(&[1.0, 4.0, 3.9, 4.0, 1.0], 0.1, &[true; 5]),
            1.0,
            "a 2.5% ripple is no narrowing"
        );
    }

    #[test]
    fn smoothing_keeps_constants_and_softens_spikes() {
        assert_eq!(bspline_smooth(&[2.0, 2.0, 2.0]), vec![2.0, 2.0, 2.0]);
        let s = bspline_smooth(&[0.0, 0.0, 6.0, 0.0, 0.0]);
        assert_eq!(s, vec![0.0, 1.0, 4.0, 1.0, 0.0]);
    }

    #[test]
    fn a_frame_within_rounding_of_the_parents_becomes_the_parents() {
        let parent = [DVec3::X, DVec3::Y, DVec3::Z];
        let nearly = [DVec3::new(1e-9, -1.0, 0.0).normalize(), DVec3::X, DVec3::Z];
        assert_eq!(
            snap_to_parent(nearly, parent),
            [-DVec3::Y, DVec3::X, DVec3::Z]
        );
        let rotated = [
            DVec3::new(1e-3, 1.0, 0.0).normalize(),
            DVec3::new(1.0, -1e-3, 0.0).normalize(),
            -DVec3::Z,
        ];
        assert_eq!(
            snap_to_parent(rotated, parent),
            rotated,
            "a real rotation is kept"
        );
    }

    #[test]
    fn near_equal_variances_keep_the_parent_frame() {
        let pca = [DVec3::Y, DVec3::Z, DVec3::X];
        let parent = [DVec3::X, DVec3::Y, DVec3::Z];
        assert_eq!(
            keep_parent_axes(pca, [1.0, 0.99, 0.985], parent, 0.05),
            parent
        );
        assert_eq!(keep_parent_axes(pca, [3.0, 2.0, 1.0], parent, 0.05), pca);
        let cyl = keep_parent_axes(pca, [3.0, 1.0, 0.99], parent, 0.05);
        assert_eq!(cyl[0], DVec3::Y);
        assert!((cyl[0].cross(cyl[1]).dot(cyl[2]) - 1.0).abs() < 1e-12);
    }
}
