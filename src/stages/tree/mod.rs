//! The OBB tree: PCA boxes split by the improved slicing rule until the termination condition
//! holds (paper 2.2, 2.3, 3.1).
//!
//! A node owns solid voxels (feature and inner) and mesh vertices. Its box is fitted to the
//! node's share of the point set P by PCA, but its extents cover the whole cubes of every voxel it
//! owns, so the union of the leaves covers every feature voxel and hence the whole surface.

mod cells;
mod forest;
mod refine;
pub mod slicing;

pub(crate) use forest::NodeShift;
pub use refine::{refine_tree, RefineParams, RefinedLeaf, Refinement, RefusedLeaf};

use crate::obb::Obb;
use crate::stages::voxel::Voxels;
use cells::{Context, Scratch};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use slicing::{choose_split, narrowing_ratio, smooth, t1_min_over_max};
use thiserror::Error;

/// Which rule splits a box (paper 2.2 and 3.2, Fig. 9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum SplitRule {
    /// The paper's improved rule (2.2): split where the minimum cross-section function f jumps
    /// the most, longest axis first, else at the barycentre; read as [`slicing`] says.
    #[cfg_attr(
        feature = "cli",
        value(help = "Split where the minimum cross-section jumps most (paper 2.2)")
    )]
    Improved,
    /// Gottschalk et al. 1996, the paper's baseline (3.2, Fig. 9): split the longest axis at the
    /// barycentre of the points.
    #[cfg_attr(
        feature = "cli",
        value(help = "Split the longest axis at the barycentre (Gottschalk et al. 1996)")
    )]
    Original,
}

/// What f counts at a plane (2.2). The paper defines f as "the minimum area of these parts" and
/// implements it as "count the number of the inner and feature voxels that intersect the
/// plane": two readings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum SectionReading {
    /// The voxel count of the smallest face-connected part of the plane's voxels (the
    /// definition; ours).
    #[cfg_attr(
        feature = "cli",
        value(help = "The smallest connected part of the plane's voxels")
    )]
    SmallestPart,
    /// Every voxel the plane crosses (the implementation paragraph, read alone; the paper
    /// profile's).
    #[cfg_attr(feature = "cli", value(help = "Every voxel the plane crosses"))]
    Whole,
}

/// How f is smoothed before its extrema are taken (2.2: the samples "are fitted by a piece of
/// cubic uniform B-spline curve").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(rename_all = "snake_case")]
pub enum Smoothing {
    /// Ours: the uniform cubic B-spline with the samples as control points, evaluated at the
    /// knots, i.e. the filter `(f[j-1] + 4 f[j] + f[j+1]) / 6`. No fit is solved for.
    Filter,
    /// The paper's reading: a least-squares fit of a uniform cubic B-spline with one control
    /// point per `samples_per_control` samples (at least 4 control points, at most one per
    /// sample), evaluated at the samples.
    LeastSquares {
        /// Samples per control point, at least 1.
        samples_per_control: u32,
    },
}

/// Which maximum the jump at a local minimum of f is measured against (2.2: "the local
/// maximum point near to it").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum JumpReading {
    /// Ours: the lower of the two highest maxima on either side (a basin's depth).
    #[cfg_attr(
        feature = "cli",
        value(help = "Against the lower of the two highest maxima on either side [ours]")
    )]
    Basin,
    /// The paper's reading: the nearest local maximum, on either side (the higher of the two
    /// when they are as near).
    #[cfg_attr(
        feature = "cli",
        value(
            name = "nearest",
            help = "Against the nearest local maximum [paper 2.2]"
        )
    )]
    NearestMaximum,
}

/// How T1 of the termination condition is read (2.3: `T1 = min f(x) / max f(x)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum T1Reading {
    /// Ours: the smallest, over the three axes, of the deepest interior minimum (a
    /// narrowing) over max f; 1 without one.
    #[cfg_attr(
        feature = "cli",
        value(help = "The deepest interior minimum over max f, on all three axes [ours]")
    )]
    InteriorMinima,
    /// The paper's text, literally: min f / max f over every sample of the longest axis.
    #[cfg_attr(
        feature = "cli",
        value(help = "min f / max f over every sample of the longest axis [paper 2.3, literally]")
    )]
    AllSamples,
    /// The paper's text with "min f" read as f's deepest interior local minimum (its ends, where
    /// a part tapers, are no narrowing), on the longest axis alone; 1 without one.
    #[cfg_attr(
        feature = "cli",
        value(
            help = "The deepest interior minimum over max f, on the longest axis alone [paper 2.3, ends excluded]"
        )
    )]
    InteriorMinimaLongest,
    /// The paper's text over the samples of the longest axis where a cut would leave enough
    /// voxels on both sides (`min_share`): the ends of a part, where f tapers to a few
    /// voxels, do not count.
    #[cfg_attr(
        feature = "cli",
        value(
            name = "cuttable",
            help = "min f / max f over the samples of the longest axis where a cut leaves enough voxels on both sides [paper 2.3, ends excluded]"
        )
    )]
    CuttableSamples,
}

/// Parameters of the OBB tree (paper 2, 2.2, 2.3, 3.1). `Default` keeps the paper's values
/// where it has one (`split_rule`, `eta`, `varsigma`, `enlarge`); every other field is ours,
/// mostly guards against endless splitting, which the paper does not have.
///
/// All fractions and ratios are dimensionless. T1 and T2 are the termination measures of 2.3,
/// with T1 read our way (see [`slicing`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TreeParams {
    /// Splitting rule (2.2; `Original` for the comparison of 3.2, Fig. 9). Default
    /// [`SplitRule::Improved`], the paper's.
    pub split_rule: SplitRule,
    /// Threshold on T1 (2.3): a node stops splitting when `T1 > eta` and `T2 > varsigma`.
    /// Range (0, 1]. Default 0.75, the paper's (2.3, 3.5). Our T1 differs from the paper's
    /// `min f / max f`: the minimum is over the interior minima of f (the narrowings) on all
    /// three axes, 1 when there is none (see [`slicing`]).
    pub eta: f64,
    /// Threshold on `T2 = l_min / l_max`, the shortest over the longest edge of the tight box
    /// (2.3): a node stops splitting when `T1 > eta` and `T2 > varsigma`. Range (0, 1].
    /// Default 0.5, the paper's (2.3, 3.5).
    pub varsigma: f64,
    /// Factor by which every leaf box is grown about its centre, so the boxes enclose the model
    /// strictly (2, first paragraph). Range [1, 10]. Default 1.1, the paper's.
    pub enlarge: f64,
    /// Smallest jump of the smoothed f, as a fraction of its maximum, at which the slicing rule
    /// splits; smaller dips are voxel noise. Range [0, 1). Default 0.1, ours: the paper gives no
    /// threshold (2.2). T1 does not use it: it counts every dip (see [`slicing`]).
    pub min_jump: f64,
    /// Two PCA variances closer than this fraction of the larger are taken as equal, and the
    /// parent's axes are kept for the equal ones (3.1, spheres and cylinders). Range [0, 1).
    /// Default 0.05, ours: the paper says "the same" and gives no tolerance.
    pub equal_variance: f64,
    /// Guard: a node with fewer solid voxels than this is not split. Unit: voxels; any value
    /// (0 turns this absolute minimum off). Default 8, ours: the paper has no guard.
    pub min_voxels: usize,
    /// Guard: a node holding less than this fraction of the model's solid voxels is not split
    /// (unless `min_fill` says otherwise), so the guard does not depend on the resolution. In
    /// a node of at least twice that many voxels, a cut also counts, for T1 and for the split,
    /// only where it leaves that many on each side. Range [0, 1). Default 0.03, ours
    /// (measured: against 0.01, a third fewer boxes and cage vertices for a 3% looser volume
    /// ratio).
    pub min_share: f64,
    /// Guard: a node under `min_share` is still split while its voxels fill at most this
    /// fraction of its box's volume (a thin curled part in a large box), down to `min_voxels`.
    /// Range [0, 1]. Default 0.2, ours (when it was added, the octopus's volume ratio halved,
    /// 13.9 to 6.9, for a tenth more boxes overall; with today's improvement, 8.29 to 4.57).
    pub min_fill: f64,
    /// Our addition to the termination condition of 2.3: a box whose voxels fill less than
    /// this fraction of its volume is split even when T1 and T2 pass (a part and a far-off limb
    /// in one mostly empty box). Range [0, 1]; 0 gives the paper's condition. Default 0.15,
    /// ours (when it was added, the horse at (0.75, 0.3) went from a volume ratio of 3.47 to
    /// 2.41; with today's improvement, 2.87 to 2.41).
    pub min_stop_fill: f64,
    /// Guard: a node whose longest edge is below this fraction of the root box's longest edge
    /// is not split. Range [0, 1). Default 0 (off), ours: the paper has no guard.
    pub min_length_of_root: f64,
    /// Guard: nodes at this depth are not split (the root has depth 0). Any value. Default 12,
    /// ours: a backstop against endless splitting, which the paper does not guard against.
    pub max_depth: usize,
    /// Guard: no split that would make more than this many leaves. Any value. Default 256,
    /// ours: a backstop like `max_depth`.
    pub max_leaves: usize,
    /// What f counts at a plane (2.2). Default [`SectionReading::SmallestPart`].
    pub section: SectionReading,
    /// How f is smoothed (2.2). Default [`Smoothing::Filter`], ours.
    pub smoothing: Smoothing,
    /// Which maximum a jump is measured against (2.2). Default [`JumpReading::Basin`], ours.
    pub jump: JumpReading,
    /// How T1 is read (2.3). Default [`T1Reading::InteriorMinima`], ours.
    pub t1: T1Reading,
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
            section: SectionReading::SmallestPart,
            smoothing: Smoothing::Filter,
            jump: JumpReading::Basin,
            t1: T1Reading::InteriorMinima,
        }
    }
}

impl TreeParams {
    /// The paper's tree: its thresholds, its readings of f's smoothing, of the jump and of T1
    /// (2.2, 2.3), no noise threshold on jumps and no fill rule. The guards against endless
    /// splitting stay (they only stop a split, and the report says when one fired).
    pub fn paper() -> TreeParams {
        TreeParams {
            min_jump: 0.0,
            min_stop_fill: 0.0,
            section: SectionReading::Whole,
            smoothing: PAPER_SMOOTHING,
            jump: JumpReading::NearestMaximum,
            t1: PAPER_T1,
            ..TreeParams::default()
        }
    }
}

/// The smoothing of the paper profile: a least-squares fit with one control point per 8
/// samples. With the other readings of the profile, Homer gets 13 OBBs (Table 1: 12), against
/// 20 with 4 samples per control point and 13 with the filter, at a max scaled distance of
/// 0.129 (docs/paper-profile.md).
pub const PAPER_SMOOTHING: Smoothing = Smoothing::LeastSquares {
    samples_per_control: 8,
};

/// The T1 reading of the paper profile: min f / max f with min f the deepest interior minimum,
/// on all three axes: our reading, kept in the paper profile because of the four readings
/// measured on Homer (docs/paper-profile.md) it is the one that comes within Table 1's
/// count: 13 OBBs against 12; over every sample of the longest axis 70, over its cuttable
/// samples 43, its interior minima alone 8.
pub const PAPER_T1: T1Reading = T1Reading::InteriorMinima;

/// Bad tree parameters, or nothing to build a tree from.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum TreeError {
    /// A field of [`TreeParams`] is out of its documented range.
    #[error("invalid {name} {value}: expected a value in {range}")]
    BadParam {
        /// The field's name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The valid range, as text (`"(0, 1]"`).
        range: &'static str,
    },
    /// The grid has no feature or inner voxel.
    #[error("the model has no solid voxels")]
    NoVoxels,
    /// A leaf asked to be refined (3.4, Fig. 18) is not a leaf of the tree.
    #[error("no leaf of the tree has id {id}; the leaves' ids (the `id` of each entry of `boxes` in --obbs FILE.json) are {}", list(.leaves))]
    UnknownLeaf {
        /// The id asked for.
        id: usize,
        /// The ids of the tree's leaves.
        leaves: Vec<usize>,
    },
    /// The region asked to be refined (3.4, Fig. 18) holds no leaf's centre.
    #[error("no leaf's centre lies in the region {lo:?} to {hi:?}; the leaves' ids are {}, their centres are in --obbs FILE.json", list(.leaves))]
    NoLeafInRegion {
        /// Lower corner of the region, model coordinates.
        lo: [f64; 3],
        /// Upper corner of the region, model coordinates.
        hi: [f64; 3],
        /// The ids of the tree's leaves.
        leaves: Vec<usize>,
    },
    /// The region is not a box: a corner not finite, or a lower corner above the upper one.
    #[error(
        "invalid refinement region {lo:?} to {hi:?}: expected finite corners X0,Y0,Z0 <= X1,Y1,Z1"
    )]
    BadRegion {
        /// Lower corner, as given.
        lo: [f64; 3],
        /// Upper corner, as given.
        hi: [f64; 3],
    },
    /// The tree to refine was not made from this voxelization and model.
    #[error("the tree to refine was not built from this voxelization: refine a tree from the same model and voxel parameters")]
    ForeignTree,
    /// A node asked for (by [`slicing::node_sections`]) is not in the tree.
    #[error("no node of the tree has id {id}; its ids are 0 to {}", .nodes.saturating_sub(1))]
    UnknownNode {
        /// The id asked for.
        id: usize,
        /// How many nodes the tree has.
        nodes: usize,
    },
}

/// Ids as a comma-separated list.
fn list(ids: &[usize]) -> String {
    ids.iter()
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

/// One node of the tree; leaves carry the boxes that go into the union.
#[derive(Debug, Clone, Serialize)]
pub struct TreeNode {
    /// Node id (index in `ObbTree::nodes`).
    pub id: usize,
    /// Parent id, `None` for the root.
    pub parent: Option<usize>,
    /// Depth in the tree, 0 for the root.
    pub depth: usize,
    /// Tight box (not yet enlarged), axes sorted longest first.
    pub obb: Obb,
    /// Children ids (two, lower half first), empty for a leaf.
    pub children: Vec<usize>,
    /// Number of solid (feature and inner) voxels owned.
    pub voxels: usize,
    /// Number of mesh vertices owned.
    pub vertices: usize,
    /// T1 of 2.3 as we read it: the smallest narrowing ratio over the three axes, in [0, 1]
    /// (see [`slicing`]).
    pub t1: f64,
    /// T2 of 2.3: shortest over longest edge of `obb`, in (0, 1].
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
        /// Local axis of the node's box: 0 longest, 2 shortest.
        axis: usize,
        /// Position of the plane along that axis, relative to the box centre, in model units.
        position: f64,
        /// The jump of the smoothed f at the split, in voxels (f counts voxels).
        jump: f64,
    },
    /// Split at the barycentre along local axis 0 (the original rule, or the fallback).
    SplitAtBarycentre {
        /// Position of the plane along the longest axis, relative to the box centre, in model
        /// units.
        position: f64,
    },
    /// Termination condition met: `T1 > eta` and `T2 > varsigma`.
    Terminated,
    /// A guard stopped the splitting.
    Guard {
        /// The guard that fired.
        guard: Guard,
    },
    /// A leaf of a refinement (3.4, Fig. 18) at the depth asked for, which the termination
    /// condition would have split further.
    RefineDepthReached,
}

/// The guards against endless splitting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Guard {
    /// Too few voxels: [`TreeParams::min_voxels`], or [`TreeParams::min_share`] with the box
    /// filled over [`TreeParams::min_fill`].
    MinVoxels,
    /// Longest edge under [`TreeParams::min_length_of_root`].
    MinLength,
    /// At [`TreeParams::max_depth`].
    MaxDepth,
    /// A split would exceed [`TreeParams::max_leaves`].
    MaxLeaves,
    /// No plane splits the node into two non-empty parts.
    Unsplittable,
}

/// The OBB tree, the output of [`build_tree`].
#[derive(Debug, Clone, Serialize)]
pub struct ObbTree {
    /// Every node, root first, in the order they were fitted (parents before children).
    pub nodes: Vec<TreeNode>,
    /// Leaf ids, in the order their boxes are handed on.
    pub leaves: Vec<usize>,
    /// The leaf boxes enlarged by [`TreeParams::enlarge`], one per entry of `leaves`.
    pub boxes: Vec<Obb>,
    /// The voxels (linear grid indices, see [`Voxels::index`]) each leaf owns, one list per
    /// entry of `leaves`.
    #[serde(skip)]
    pub leaf_cells: Vec<Vec<u32>>,
    /// The mesh vertices (indices into the model's positions) each leaf owns, one list per entry
    /// of `leaves`: with `leaf_cells`, what [`refine_tree`] slices further.
    #[serde(skip)]
    pub leaf_vertices: Vec<Vec<u32>>,
}

impl ObbTree {
    /// How many nodes a guard stopped, per guard, in the order the guards first fired.
    pub(crate) fn guard_counts(&self) -> Vec<(Guard, usize)> {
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
        if let Smoothing::LeastSquares {
            samples_per_control,
        } = self.smoothing
        {
            let n = samples_per_control as f64;
            check("samples per control point", n, n >= 1.0, "[1, inf)")?;
        }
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

/// Builds the OBB tree of the voxelized model (Alg. 1, lines 2-8): `vertices` are the mesh
/// vertices in model units (the first part of P; the inner-voxel centres come from `voxels`).
pub fn build_tree(
    voxels: &Voxels,
    vertices: &[DVec3],
    params: &TreeParams,
) -> Result<ObbTree, TreeError> {
    params.validate()?;
    let all_cells = voxels.solid_cells();
    if all_cells.is_empty() {
        return Err(TreeError::NoVoxels);
    }
    let all_vertices: Vec<u32> = (0..vertices.len() as u32).collect();
    let mut builder = Builder::new(voxels, vertices, params, all_cells.len(), Vec::new(), 1);
    builder.stack.push(Pending {
        cells: all_cells,
        verts: all_vertices,
        parent: None,
        parent_axes: voxels.axes,
        rule: Rule::Usual,
    });
    builder.grow();
    let mut leaf_cells = builder.leaf_cells;
    leaf_cells.sort_by_key(|leaf| leaf.0);
    let mut leaves = Vec::with_capacity(leaf_cells.len());
    let mut cells = Vec::with_capacity(leaf_cells.len());
    let mut verts = Vec::with_capacity(leaf_cells.len());
    for (id, c, v) in leaf_cells {
        leaves.push(id);
        cells.push(c);
        verts.push(v);
    }
    let boxes = leaves
        .iter()
        .map(|&l| builder.nodes[l].obb.scaled(params.enlarge))
        .collect();
    Ok(ObbTree {
        nodes: builder.nodes,
        leaves,
        boxes,
        leaf_cells: cells,
        leaf_vertices: verts,
    })
}

/// Which rule decides whether a node is split.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Rule {
    /// The termination condition (2.3) and every guard.
    Usual,
    /// Refinement (3.4, Fig. 18): split whatever the termination condition says, this many more
    /// levels (at least 1), unless a guard against endless splitting refuses.
    Forced(usize),
    /// Refinement's last level: a leaf, whatever the termination condition says.
    Last,
}

/// A node waiting to be fitted: its voxels and vertices, its parent and the parent's axes.
struct Pending {
    cells: Vec<u32>,
    verts: Vec<u32>,
    parent: Option<usize>,
    parent_axes: [DVec3; 3],
    rule: Rule,
}

/// What the tree measures of a node: f along each axis, smoothed, where a cut may go, T1, T2.
struct Examined {
    sections: Vec<Vec<f64>>,
    smooth: Vec<Vec<f64>>,
    cuttable: Vec<Vec<bool>>,
    t1: f64,
    t2: f64,
}

/// The tree being grown: its nodes, its leaves' voxels and vertices, and the nodes still to fit.
struct Builder<'a> {
    ctx: Context<'a>,
    params: &'a TreeParams,
    cell_volume: f64,
    /// The guard's minimum: `min_voxels`, or `min_share` of the model's solid voxels.
    min_voxels: usize,
    /// Longest edge of the root box, the scale of `min_length_of_root` (set when the root is
    /// fitted).
    root_length: f64,
    scratch: Scratch,
    nodes: Vec<TreeNode>,
    /// (id, cells, vertices) of each leaf made, in the order made.
    leaf_cells: Vec<(usize, Vec<u32>, Vec<u32>)>,
    /// Leaves, with the nodes on the stack counted as future leaves.
    open_leaves: usize,
    stack: Vec<Pending>,
}

impl<'a> Builder<'a> {
    fn new(
        voxels: &'a Voxels,
        vertices: &'a [DVec3],
        params: &'a TreeParams,
        solid_voxels: usize,
        nodes: Vec<TreeNode>,
        open_leaves: usize,
    ) -> Builder<'a> {
        let root_length = nodes.first().map_or(0.0, |r| r.obb.hi[0] - r.obb.lo[0]);
        Builder {
            ctx: Context::new(voxels, vertices),
            params,
            cell_volume: voxels.size.powi(3),
            min_voxels: params
                .min_voxels
                .max((params.min_share * solid_voxels as f64).ceil() as usize),
            root_length,
            scratch: Scratch::new(voxels.kinds.len()),
            nodes,
            leaf_cells: Vec::new(),
            open_leaves,
            stack: Vec::new(),
        }
    }

    fn fill(&self, obb: &Obb, cells: usize) -> f64 {
        cells as f64 * self.cell_volume / obb.volume()
    }

    /// f along each axis, smoothed, the cuttable samples, T1 and T2 of a node's box.
    fn examine(&mut self, cells: &[u32], obb: &Obb) -> Examined {
        let (ctx, params) = (&self.ctx, self.params);
        let sections: Vec<Vec<f64>> = (0..3)
            .map(|axis| ctx.sections(cells, obb, axis, params.section, &mut self.scratch))
            .collect();
        let smooth: Vec<Vec<f64>> = sections
            .iter()
            .map(|f| smooth(f, params.smoothing))
            .collect();
        // A narrowing counts, for T1 and for the split, only where a cut would leave enough
        // voxels on both sides; small nodes, split only because they fill their box poorly
        // (see `min_fill`), may cut off small parts, down to the absolute minimum.
        let side_min = if cells.len() >= 2 * self.min_voxels {
            self.min_voxels
        } else {
            params.min_voxels
        }
        .max(1);
        let cuttable: Vec<Vec<bool>> = (0..3)
            .map(|axis| {
                let below = ctx.below_counts(cells, obb, axis);
                below
                    .iter()
                    .map(|&n| n >= side_min && cells.len() - n >= side_min)
                    .collect()
            })
            .collect();
        let t1 = match params.t1 {
            // Ours looks along all three axes: the gap between two legs shows only across
            // them, not along the legs (where the smallest part is one leg all the way).
            T1Reading::InteriorMinima => smooth
                .iter()
                .zip(&cuttable)
                .map(|(g, ok)| narrowing_ratio(g, 0.0, ok, params.jump))
                .fold(1.0, f64::min),
            T1Reading::AllSamples => t1_min_over_max(&smooth[0], None),
            T1Reading::InteriorMinimaLongest => {
                narrowing_ratio(&smooth[0], 0.0, &cuttable[0], params.jump)
            }
            T1Reading::CuttableSamples => t1_min_over_max(&smooth[0], Some(&cuttable[0])),
        };
        // A slab's boxes are as thin as its grid ([`Voxels::slab`]): their shape is that of
        // their footprint, the middle over the longest edge.
        let short = if ctx.voxels.slab { 1 } else { 2 };
        let t2 = (obb.hi[short] - obb.lo[short]) / (obb.hi[0] - obb.lo[0]);
        Examined {
            sections,
            smooth,
            cuttable,
            t1,
            t2,
        }
    }

    /// Why a node is not split, or `None` to split it. Refinement (`forced`) passes over the
    /// termination condition and the share guard, which decide how coarse the tree is, but not
    /// over the guards against endless splitting: the absolute `min_voxels`, `min_length`,
    /// `max_depth` and `max_leaves`.
    fn stop(
        &self,
        obb: &Obb,
        cells: usize,
        depth: usize,
        ex: &Examined,
        forced: bool,
    ) -> Option<Outcome> {
        let params = self.params;
        let fill = self.fill(obb, cells);
        let guard = |guard| Some(Outcome::Guard { guard });
        if !forced && ex.t1 > params.eta && ex.t2 > params.varsigma && fill >= params.min_stop_fill
        {
            Some(Outcome::Terminated)
        } else if cells < params.min_voxels
            || (!forced && cells < self.min_voxels && fill > params.min_fill)
        {
            guard(Guard::MinVoxels)
        } else if obb.hi[0] - obb.lo[0] < params.min_length_of_root * self.root_length {
            guard(Guard::MinLength)
        } else if depth >= params.max_depth {
            guard(Guard::MaxDepth)
        } else if self.open_leaves + 1 > params.max_leaves {
            guard(Guard::MaxLeaves)
        } else {
            None
        }
    }

    /// Splits node `id` by the slicing rule (2.2) and puts its halves on the stack, each to be
    /// split by `rule`; false (the node untouched) when no plane splits it.
    fn split(
        &mut self,
        id: usize,
        cells: &[u32],
        verts: &[u32],
        ex: &Examined,
        rule: Rule,
    ) -> bool {
        let obb = self.nodes[id].obb;
        let chosen = choose_split(
            &self.ctx,
            cells,
            verts,
            &obb,
            &ex.smooth,
            &ex.cuttable,
            self.params,
        );
        let Some((outcome, axis, position)) = chosen else {
            return false;
        };
        self.nodes[id].outcome = outcome;
        let (lo, hi) = self.ctx.partition(cells, verts, &obb, axis, position);
        self.open_leaves += 1;
        // Push the upper half first so the lower half is popped (and numbered) first.
        for (cells, verts) in [hi, lo] {
            self.stack.push(Pending {
                cells,
                verts,
                parent: Some(id),
                parent_axes: obb.axes,
                rule,
            });
        }
        true
    }

    /// Fits and splits the nodes on the stack until none is left.
    fn grow(&mut self) {
        while let Some(Pending {
            cells,
            verts,
            parent,
            parent_axes,
            rule,
        }) = self.stack.pop()
        {
            let depth = parent.map_or(0, |p| self.nodes[p].depth + 1);
            let obb = self
                .ctx
                .fit(&cells, &verts, parent_axes, self.params.equal_variance);
            if parent.is_none() {
                self.root_length = obb.hi[0] - obb.lo[0];
            }
            let ex = self.examine(&cells, &obb);
            let id = self.nodes.len();
            if let Some(p) = parent {
                self.nodes[p].children.push(id);
            }
            let stop = self.stop(
                &obb,
                cells.len(),
                depth,
                &ex,
                matches!(rule, Rule::Forced(_)),
            );
            self.nodes.push(TreeNode {
                id,
                parent,
                depth,
                obb,
                children: Vec::new(),
                voxels: cells.len(),
                vertices: verts.len(),
                t1: ex.t1,
                t2: ex.t2,
                outcome: stop.unwrap_or(Outcome::RefineDepthReached),
            });
            let children = match rule {
                Rule::Usual => Rule::Usual,
                Rule::Forced(1) => Rule::Last,
                Rule::Forced(k) => Rule::Forced(k - 1),
                Rule::Last => {
                    self.leaf_cells.push((id, cells, verts));
                    continue;
                }
            };
            if stop.is_some() {
                self.leaf_cells.push((id, cells, verts));
            } else if !self.split(id, &cells, &verts, &ex, children) {
                self.nodes[id].outcome = Outcome::Guard {
                    guard: Guard::Unsplittable,
                };
                self.leaf_cells.push((id, cells, verts));
            }
        }
    }
}
