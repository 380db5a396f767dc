//! The slicing rule (paper 2.2, 3.2, Fig. 4, Fig. 9): where a node's box is split. The
//! improved rule smooths the minimum cross-section function f of each axis and splits at the
//! interior minimum with the biggest jump, longest axis first. Without a jump on any axis, or
//! under the original rule (Gottschalk et al. 1996), the box is split across its longest axis
//! at the barycentre of its points. This module also gives T1 of the termination condition
//! (2.3).
//!
//! f samples planes at voxel spacing. Where the text allows more than one reading, each is a
//! field of [`TreeParams`] ([`super::SectionReading`], [`super::Smoothing`],
//! [`super::JumpReading`], [`super::T1Reading`]); ours are the defaults, and
//! [`TreeParams::paper`] takes the paper profile's (docs/paper-profile.md):
//!
//! - **f.** The count of the smallest face-connected part of the node's voxels that the plane
//!   crosses (the paper's definition; ours), or of all of them (its implementation paragraph;
//!   the paper profile).
//! - **Smoothing.** The paper fits a cubic uniform B-spline to the samples of f (2.2,
//!   Fig. 4c). Ours takes the uniform cubic B-spline whose control points are the samples,
//!   evaluated at the knots: the three-tap filter `(f[j-1] + 4 f[j] + f[j+1]) / 6` (ends
//!   clamped), no fit solved for. The paper profile fits by least squares (`bspline_fit`).
//! - **Jump.** The paper measures the jump at a local minimum against "the local maximum point
//!   near to it" (the paper profile). Ours measures it against the lower of the two highest
//!   maxima on either side: a part boundary is a narrowing with a larger part on each side, and
//!   with the nearer maximum only, a small ripple next to a minimum would hide a deep dip.
//!   Minima at the ends of an axis are tapers, not narrowings, and are not split at; ours
//!   ignores jumps under `min_jump` of max f as noise (the paper gives no threshold).
//! - **T1.** The paper has `T1 = min f / max f`. Ours, kept in the paper profile, takes the
//!   minimum over the interior minima of f only (the narrowings), 1 when there is none, on
//!   each of the three axes, and T1 is the smallest of the three: over all samples, min f is
//!   near zero at the rounded ends of almost every part, so T1 would rarely pass `eta`. Every
//!   dip counts for T1 (no `min_jump`), where a cut there would leave enough voxels on each
//!   side (`min_share`), as for the split.

use super::cells::Context;
use super::{Builder, JumpReading, ObbTree, Outcome, Smoothing, SplitRule, TreeError, TreeParams};
use crate::obb::Obb;
use crate::stages::voxel::Voxels;
use glam::DVec3;
use serde::Serialize;

/// What the slicing rule saw at one node of a tree (2.2, Fig. 4): f along each local axis, raw
/// and smoothed, its extrema and the cut the rule chose. For looking at f (`examples/fplot.rs`
/// draws it); the tree itself does not keep it.
#[derive(Debug, Clone, Serialize)]
pub struct NodeSections {
    /// The node's id in the tree.
    pub node: usize,
    /// One entry per local axis of the node's box, longest first.
    pub axes: Vec<AxisSections>,
    /// Where the node was split, `None` for a leaf.
    pub cut: Option<Cut>,
    /// T1 and T2 of 2.3 at the node, as the tree computed them.
    pub t1: f64,
    /// T2 = shortest over longest edge of the node's box.
    pub t2: f64,
}

/// f along one local axis of a node's box: one entry per sample plane, at voxel spacing.
#[derive(Debug, Clone, Serialize)]
pub struct AxisSections {
    /// Each plane's position along the axis, relative to the box centre, in model units.
    pub positions: Vec<f64>,
    /// f at each plane: a voxel count, as `TreeParams::section` reads it.
    pub raw: Vec<f64>,
    /// f smoothed as `TreeParams::smoothing` says: the curve the extrema are taken on.
    pub smooth: Vec<f64>,
    /// The interior local minima of the smoothed f, in order along the axis, each with its
    /// jump as `TreeParams::jump` reads it.
    pub minima: Vec<Minimum>,
    /// The samples of the smoothed f's local maxima (an end counts when it is higher than its
    /// one neighbour), in order along the axis.
    pub maxima: Vec<usize>,
    /// Whether a cut at each plane would leave enough voxels on both sides (`min_share`).
    pub cuttable: Vec<bool>,
}

/// An interior local minimum of the smoothed f.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Minimum {
    /// Its sample (the middle of a plateau).
    pub sample: usize,
    /// The smoothed f there, in voxels.
    pub value: f64,
    /// The jump there, in voxels.
    pub jump: f64,
}

/// The cut that split a node.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Cut {
    /// The local axis cut across: 0 longest, 2 shortest.
    pub axis: usize,
    /// The plane's position along that axis, relative to the box centre, in model units.
    pub position: f64,
    /// At a jump: the minimum's sample and the jump, in voxels; `None` at the barycentre.
    pub jump: Option<(usize, f64)>,
}

/// What the slicing rule saw at node `node` of `tree`, which [`super::build_tree`] built from
/// `voxels` and `vertices` with `params` (an [`ObbTree`] from a refinement works too). The
/// node's voxels are found again by replaying the cuts from the root, then f is measured as
/// the tree measures it. Errors: [`TreeError::UnknownNode`]; [`TreeError::ForeignTree`] when
/// the replay does not give the node's voxel count (another voxelization or other parameters).
pub fn node_sections(
    voxels: &Voxels,
    vertices: &[DVec3],
    tree: &ObbTree,
    params: &TreeParams,
    node: usize,
) -> Result<NodeSections, TreeError> {
    params.validate()?;
    let nodes = &tree.nodes;
    if node >= nodes.len() {
        return Err(TreeError::UnknownNode {
            id: node,
            nodes: nodes.len(),
        });
    }
    let mut path = vec![node];
    while let Some(p) = nodes[*path.last().expect("never empty")].parent {
        path.push(p);
    }
    path.reverse();
    let mut cells = voxels.solid_cells();
    let mut verts: Vec<u32> = (0..vertices.len() as u32).collect();
    let mut builder = Builder::new(voxels, vertices, params, cells.len(), Vec::new(), 1);
    for pair in path.windows(2) {
        let parent = &nodes[pair[0]];
        let (axis, position) = match parent.outcome {
            Outcome::SplitAtJump { axis, position, .. } => (axis, position),
            Outcome::SplitAtBarycentre { position } => (0, position),
            _ => return Err(TreeError::ForeignTree),
        };
        let (lo, hi) = builder
            .ctx
            .partition(&cells, &verts, &parent.obb, axis, position);
        (cells, verts) = if parent.children.first() == Some(&pair[1]) {
            lo
        } else {
            hi
        };
    }
    let n = &nodes[node];
    if cells.len() != n.voxels || verts.len() != n.vertices {
        return Err(TreeError::ForeignTree);
    }
    let ex = builder.examine(&cells, &n.obb);
    let axes = (0..3)
        .map(|axis| {
            let g = &ex.smooth[axis];
            AxisSections {
                positions: (0..g.len())
                    .map(|j| builder.ctx.sample_position(&n.obb, axis, j))
                    .collect(),
                raw: ex.sections[axis].clone(),
                smooth: g.clone(),
                minima: interior_minima(g, params.jump)
                    .into_iter()
                    .map(|(sample, value, jump)| Minimum {
                        sample,
                        value,
                        jump,
                    })
                    .collect(),
                maxima: local_maxima(g),
                cuttable: ex.cuttable[axis].clone(),
            }
        })
        .collect();
    let cut = match n.outcome {
        Outcome::SplitAtJump { axis, position, .. } => Some(Cut {
            axis,
            position,
            jump: biggest_jump(
                &ex.smooth[axis],
                params.min_jump,
                &ex.cuttable[axis],
                params.jump,
            ),
        }),
        Outcome::SplitAtBarycentre { position } => Some(Cut {
            axis: 0,
            position,
            jump: None,
        }),
        _ => None,
    };
    Ok(NodeSections {
        node,
        axes,
        cut,
        t1: n.t1,
        t2: n.t2,
    })
}

/// Picks the split of a node: (outcome, local axis, position along it relative to the centre).
/// A split at a jump is taken only at samples marked `cuttable` (enough voxels on each side): a
/// jump next to the end of the box would cut off a sliver that the guards then stop.
pub(super) fn choose_split(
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
            if let Some((sample, jump)) =
                biggest_jump(g, params.min_jump, &cuttable[axis], params.jump)
            {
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

/// T1 of 2.3 for one axis, as we read it (the paper: `min f / max f` over all of f):
/// `min f / max f`, where the minimum is taken over the interior local minima of `f` whose jump
/// passes `min_jump` (the narrowings) and that are `cuttable`, and 1 when there is none. In
/// [0, 1].
///
/// The tree passes `min_jump = 0`: every dip counts. Counting only the dips the slicing rule
/// splits at (`min_jump = 0.1`) was measured: homer drops from 21 boxes to 10, but its arms and
/// head then share one box and the volume ratio goes from 2.9 to 4.1.
///
/// Taken over all samples, `min f` is near zero at the rounded ends of almost every part, so
/// T1 would never pass `eta` and every box would split until a guard stops it. The paper says
/// T1 "will be closer to 1 if the mesh is smoother": a part without a narrowing is smooth in
/// this sense, however it tapers at its ends; a long smooth part is still split by T2.
pub(crate) fn narrowing_ratio(
    g: &[f64],
    min_jump: f64,
    cuttable: &[bool],
    reading: JumpReading,
) -> f64 {
    let max = g.iter().cloned().fold(0.0, f64::max);
    if max <= 0.0 {
        return 1.0;
    }
    interior_minima(g, reading)
        .iter()
        .filter(|m| m.2 > min_jump * max && cuttable[m.0])
        .map(|m| m.1 / max)
        .fold(1.0, f64::min)
}

/// T1 as the paper writes it (2.3): `min f / max f` over the samples of `g`, or over those
/// marked in `among` (1 when none is marked or f is 0 everywhere).
pub(crate) fn t1_min_over_max(g: &[f64], among: Option<&[bool]>) -> f64 {
    let max = g.iter().cloned().fold(0.0, f64::max);
    let min = g
        .iter()
        .enumerate()
        .filter(|&(j, _)| among.map_or(true, |ok| ok[j]))
        .map(|(_, &v)| v)
        .fold(f64::INFINITY, f64::min);
    if max > 0.0 && min.is_finite() {
        min / max
    } else {
        1.0
    }
}

/// The samples of f smoothed as `smoothing` says.
pub(crate) fn smooth(f: &[f64], smoothing: Smoothing) -> Vec<f64> {
    match smoothing {
        Smoothing::Filter => bspline_smooth(f),
        Smoothing::LeastSquares {
            samples_per_control,
        } => {
            let per = samples_per_control.max(1) as usize;
            bspline_fit(f, f.len().div_ceil(per).max(4))
        }
    }
}

/// The least-squares fit of a uniform cubic B-spline with `controls` control points to the
/// samples `f` (placed evenly over the curve's parameter range, the first at its start, the
/// last at its end), evaluated at the samples and clamped at 0 (2.2, the paper's reading). With
/// no more samples
/// than control points, the samples come back as they are: nothing to smooth.
pub(crate) fn bspline_fit(f: &[f64], controls: usize) -> Vec<f64> {
    let n = f.len();
    if n <= controls || controls < 4 {
        return f.to_vec();
    }
    let segments = controls - 3;
    // Sample j lies in segment s at local parameter t; its four basis weights act on the control
    // points s..s+4.
    let basis = |j: usize| -> (usize, [f64; 4]) {
        let u = j as f64 / (n - 1) as f64 * segments as f64;
        let s = (u.floor() as usize).min(segments - 1);
        let t = u - s as f64;
        let w = [
            (1.0 - t).powi(3) / 6.0,
            (3.0 * t.powi(3) - 6.0 * t * t + 4.0) / 6.0,
            (-3.0 * t.powi(3) + 3.0 * t * t + 3.0 * t + 1.0) / 6.0,
            t.powi(3) / 6.0,
        ];
        (s, w)
    };
    // The normal equations: a banded symmetric positive definite system (bandwidth 3).
    let mut a = vec![vec![0.0; controls]; controls];
    let mut b = vec![0.0; controls];
    for (j, &fj) in f.iter().enumerate() {
        let (s, w) = basis(j);
        for p in 0..4 {
            b[s + p] += w[p] * fj;
            for q in 0..4 {
                a[s + p][s + q] += w[p] * w[q];
            }
        }
    }
    let c = solve_spd(a, b);
    // A fit can ring below zero beside a steep end; an area cannot.
    (0..n)
        .map(|j| {
            let (s, w) = basis(j);
            (0..4).map(|p| w[p] * c[s + p]).sum::<f64>().max(0.0)
        })
        .collect()
}

/// Solves `a x = b` for a symmetric positive definite `a` by Cholesky decomposition.
fn solve_spd(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for k in 0..n {
        let d = (a[k][k] - (0..k).map(|m| a[k][m] * a[k][m]).sum::<f64>()).max(1e-300);
        a[k][k] = d.sqrt();
        for i in k + 1..n {
            let v = (a[i][k] - (0..k).map(|m| a[i][m] * a[k][m]).sum::<f64>()) / a[k][k];
            a[i][k] = v;
        }
    }
    for i in 0..n {
        b[i] = (b[i] - (0..i).map(|m| a[i][m] * b[m]).sum::<f64>()) / a[i][i];
    }
    for i in (0..n).rev() {
        b[i] = (b[i] - (i + 1..n).map(|m| a[m][i] * b[m]).sum::<f64>()) / a[i][i];
    }
    b
}

/// Smooths samples with a uniform cubic B-spline that has the samples as control points, and
/// evaluates it at the knots: `(f[j-1] + 4 f[j] + f[j+1]) / 6`, ends clamped. Ours: the paper
/// fits a cubic uniform B-spline to the samples (2.2, Fig. 4c); this three-tap filter solves no
/// fit. The B-spline approximates rather than interpolates, which is what removes voxel noise.
pub(crate) fn bspline_smooth(f: &[f64]) -> Vec<f64> {
    let n = f.len();
    (0..n)
        .map(|j| {
            let a = f[j.saturating_sub(1)];
            let c = f[(j + 1).min(n - 1)];
            (a + 4.0 * f[j] + c) / 6.0
        })
        .collect()
}

/// The interior local minimum with the biggest jump, as (sample index, jump), among those whose
/// sample is `cuttable` (2.2).
///
/// Extrema are taken on runs of equal values, so plateaus count once and minima and maxima
/// interlace. The jump at a minimum is measured, our way, against the lower of the two highest
/// maxima on either side of it (the paper: against the maximum near it): a part boundary is a
/// narrowing with a larger part on each side, and the lower side bounds how deep the narrowing
/// really is. (With the nearer maximum only, a small ripple next to a minimum would hide a deep
/// dip.) Minima at the ends of the axis are tapers, not narrowings, and are not split at. Jumps
/// below `min_jump * max` are ignored as noise (the paper gives no threshold).
pub(crate) fn biggest_jump(
    g: &[f64],
    min_jump: f64,
    cuttable: &[bool],
    reading: JumpReading,
) -> Option<(usize, f64)> {
    let max = g.iter().cloned().fold(0.0, f64::max);
    interior_minima(g, reading)
        .into_iter()
        .filter(|m| m.2 > min_jump * max && cuttable[m.0])
        .fold(None, |best: Option<(usize, f64)>, m| match best {
            Some((_, b)) if b >= m.2 => best,
            _ => Some((m.0, m.2)),
        })
}

/// Interior local minima of `g` as (sample index, value, jump), in order along the axis, the
/// jump read as `reading` says. A plateau counts once (at its middle), so minima and maxima
/// interlace.
fn interior_minima(g: &[f64], reading: JumpReading) -> Vec<(usize, f64, f64)> {
    let runs = runs_of(g);
    let mut minima = Vec::new();
    for r in 1..runs.len().saturating_sub(1) {
        let v = runs[r].2;
        if runs[r - 1].2 > v && runs[r + 1].2 > v {
            let jump = match reading {
                JumpReading::Basin => {
                    let left = runs[..r].iter().map(|x| x.2).fold(0.0, f64::max);
                    let right = runs[r + 1..].iter().map(|x| x.2).fold(0.0, f64::max);
                    left.min(right) - v
                }
                JumpReading::NearestMaximum => nearest_maximum(&runs, r) - v,
            };
            minima.push(((runs[r].0 + runs[r].1) / 2, v, jump));
        }
    }
    minima
}

/// Runs of equal values of `g`: (first index, last index, value).
fn runs_of(g: &[f64]) -> Vec<(usize, usize, f64)> {
    let mut runs: Vec<(usize, usize, f64)> = Vec::new();
    for (i, &v) in g.iter().enumerate() {
        match runs.last_mut() {
            Some(r) if r.2 == v => r.1 = i,
            _ => runs.push((i, i, v)),
        }
    }
    runs
}

/// Whether run `k` is a local maximum: higher than both neighbours (than its one neighbour, at
/// an end).
fn is_maximum(runs: &[(usize, usize, f64)], k: usize) -> bool {
    let higher_than = |i: Option<usize>| i.map_or(true, |i| runs[k].2 > runs[i].2);
    higher_than(k.checked_sub(1)) && higher_than((k + 1 < runs.len()).then_some(k + 1))
}

/// The local maxima of `g` as sample indices (a plateau at its middle), in order.
fn local_maxima(g: &[f64]) -> Vec<usize> {
    let runs = runs_of(g);
    (0..runs.len())
        .filter(|&k| runs.len() > 1 && is_maximum(&runs, k))
        .map(|k| (runs[k].0 + runs[k].1) / 2)
        .collect()
}

/// The value of the local maximum nearest to run `r` (a local minimum) among the runs: on each
/// side, the first run higher than both its neighbours (or than its one neighbour, at an end);
/// the nearer of the two by sample index, the higher when they are as near.
fn nearest_maximum(runs: &[(usize, usize, f64)], r: usize) -> f64 {
    let is_max = |k: usize| is_maximum(runs, k);
    let mid = |k: usize| (runs[k].0 + runs[k].1) as f64 / 2.0;
    let left = (0..r).rev().find(|&k| is_max(k));
    let right = (r + 1..runs.len()).find(|&k| is_max(k));
    match (left, right) {
        (Some(a), Some(b)) => {
            let (da, db) = (mid(r) - mid(a), mid(b) - mid(r));
            if da < db || (da == db && runs[a].2 >= runs[b].2) {
                runs[a].2
            } else {
                runs[b].2
            }
        }
        (Some(k), None) | (None, Some(k)) => runs[k].2,
        (None, None) => runs[r].2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stages::tree::build_tree;
    use crate::testshapes::{boxes, voxelized};

    #[test]
    fn node_sections_show_the_neck_the_root_was_cut_at() {
        // A dumbbell along x: two 2-cubes joined by a thin bar; f dips across the bar.
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [2.0, 2.0, 2.0]),
            ([1.9, 0.8, 0.8], [4.1, 1.2, 1.2]),
            ([4.0, 0.0, 0.0], [6.0, 2.0, 2.0]),
        ]);
        let (voxels, vertices) = voxelized(&model, 30);
        let params = TreeParams::default();
        let tree = build_tree(&voxels, &vertices, &params).unwrap();
        let root = node_sections(&voxels, &vertices, &tree, &params, 0).unwrap();
        let cut = root.cut.expect("the root is split");
        assert_eq!(cut.axis, 0, "{cut:?}");
        let (sample, jump) = cut.jump.expect("at a jump, not the barycentre");
        let along = &root.axes[0];
        assert_eq!(along.raw.len(), along.smooth.len());
        assert_eq!(along.raw.len(), along.positions.len());
        assert!(along
            .minima
            .iter()
            .any(|m| m.sample == sample && m.jump == jump));
        // The neck is in the bar's middle third, and the cut half a voxel beside it.
        assert!(
            along.positions[sample].abs() < 0.7,
            "{}",
            along.positions[sample]
        );
        assert!((cut.position - along.positions[sample]).abs() <= 0.5 * voxels.size + 1e-12);
        assert!(along.smooth[sample] < 0.2 * along.smooth.iter().cloned().fold(0.0, f64::max));
        assert!(!along.maxima.is_empty());
        // A child is found again by replaying the cut: its f spans only its half.
        let child = tree.nodes[0].children[0];
        let half = node_sections(&voxels, &vertices, &tree, &params, child).unwrap();
        assert!(half.axes[0].raw.len() < along.raw.len());
        assert!(matches!(
            node_sections(&voxels, &vertices, &tree, &params, tree.nodes.len()),
            Err(TreeError::UnknownNode { .. })
        ));
    }

    #[test]
    fn a_least_squares_fit_keeps_a_cubic_and_smooths_noise() {
        // A cubic lies in the space of cubic B-splines over any knots: the fit gives it back.
        let cubic: Vec<f64> = (0..40)
            .map(|j| {
                let x = j as f64 / 39.0;
                2.0 + x - 3.0 * x * x + x * x * x
            })
            .collect();
        let fit = bspline_fit(&cubic, 10);
        for (j, (a, b)) in cubic.iter().zip(&fit).enumerate() {
            assert!((a - b).abs() < 1e-9, "sample {j}: {a} vs {b}");
        }
        // Alternating noise on a constant is flattened.
        let noisy: Vec<f64> = (0..40)
            .map(|j| 5.0 + if j % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let fit = bspline_fit(&noisy, 10);
        assert!(fit[5..35].iter().all(|v| (v - 5.0).abs() < 0.2), "{fit:?}");
        // Nothing to smooth with as many control points as samples.
        assert_eq!(bspline_fit(&noisy[..8], 8), noisy[..8].to_vec());
    }

    #[test]
    fn the_nearest_maximum_reading_can_differ_from_the_basin() {
        // Dips at 3 (f 1) and 5 (f 2), with a ripple peak at 4 (f 2.5) between them. The
        // basin of the dip at 3 is bounded by 6 and 7: jump 5, the biggest. Its nearest maximum
        // is the ripple: jump 1.5; the dip at 5 has the ripple and 7 as near: the higher, jump 5.
        let g = [0.0, 6.0, 3.0, 1.0, 2.5, 2.0, 7.0, 0.0];
        let near = biggest_jump(&g, 0.0, &[true; 8], JumpReading::NearestMaximum);
        let basin = biggest_jump(&g, 0.0, &[true; 8], JumpReading::Basin);
        assert_eq!(basin, Some((3, 5.0)));
        assert_eq!(near, Some((5, 5.0)));
    }

    #[test]
    fn t1_as_the_paper_writes_it() {
        let g = [1.0, 4.0, 2.0, 4.0, 1.0];
        assert_eq!(t1_min_over_max(&g, None), 0.25);
        let inner = [false, true, true, true, false];
        assert_eq!(t1_min_over_max(&g, Some(&inner)), 0.5);
        assert_eq!(t1_min_over_max(&[0.0, 0.0], None), 1.0);
    }

    #[test]
    fn a_dip_between_two_humps_is_the_biggest_jump() {
        let g = [1.0, 5.0, 5.0, 2.0, 4.0, 4.0, 1.0];
        assert_eq!(
            biggest_jump(&g, 0.1, &[true; 7], JumpReading::Basin),
            Some((3, 2.0))
        );
    }

    #[test]
    fn monotone_and_end_minima_give_no_jump() {
        assert_eq!(
            biggest_jump(&[1.0, 2.0, 3.0, 4.0], 0.0, &[true; 4], JumpReading::Basin),
            None
        );
        assert_eq!(
            biggest_jump(
                &[4.0, 3.0, 5.0, 5.0, 5.0],
                0.5,
                &[true; 5],
                JumpReading::Basin
            ),
            None,
            "a 1/5 dip is below 0.5 * max"
        );
    }

    #[test]
    fn t1_sees_narrowings_not_tapers() {
        assert_eq!(
            narrowing_ratio(
                &[0.5, 2.0, 4.0, 2.0, 0.5],
                0.1,
                &[true; 5],
                JumpReading::Basin
            ),
            1.0,
            "a blob tapering at both ends"
        );
        assert_eq!(
            narrowing_ratio(
                &[1.0, 4.0, 1.0, 4.0, 1.0],
                0.1,
                &[true; 5],
                JumpReading::Basin
            ),
            0.25,
            "a neck at a quarter of the max"
        );
        assert_eq!(
            narrowing_ratio(&[0.0, 0.0], 0.1, &[true; 2], JumpReading::Basin),
            1.0
        );
        assert_eq!(
            narrowing_ratio(
                &[1.0, 4.0, 3.9, 4.0, 1.0],
                0.1,
                &[true; 5],
                JumpReading::Basin
            ),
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
}
