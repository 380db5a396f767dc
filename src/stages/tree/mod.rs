//! The OBB tree: PCA boxes split by the improved slicing rule until the termination condition
//! holds (paper 2.2, 2.3, 3.1).
//!
//! A node owns solid voxels (feature and inner) and mesh vertices. Its box is fitted to the
//! node's share of the point set P by PCA, but its extents cover the whole cubes of every voxel it
//! owns, so the union of the leaves covers every feature voxel and hence the whole surface.

mod cells;
pub mod slicing;

use crate::obb::Obb;
use crate::stages::voxel::Voxels;
use cells::{Context, Scratch};
use glam::DVec3;
use serde::Serialize;
use slicing::{bspline_smooth, choose_split, narrowing_ratio};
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
#[derive(Debug, Clone, PartialEq, Serialize)]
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
    pub min_length_of_root: f64,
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
            min_length_of_root: 0.0,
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
            self.min_length_of_root,
            (0.0..1.0).contains(&self.min_length_of_root),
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
    // Longest edge of the root box, the scale of `min_length_of_root` (set when the root is fitted).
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
        } else if obb.hi[0] - obb.lo[0] < params.min_length_of_root * root_length {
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
