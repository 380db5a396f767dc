//! The slicing rule (paper 2.2, 3.2, Fig. 4, Fig. 9): where a node's box is split. The
//! improved rule smooths the minimum cross-section function f of each axis and splits at the
//! interior minimum with the biggest jump, longest axis first. Without a jump on any axis, or
//! under the original rule (Gottschalk et al. 1996), the box is split across its longest axis
//! at the barycentre of its points. This module also gives T1 of the termination condition
//! (2.3).
//!
//! f samples planes at voxel spacing; f(x) is the voxel count of the smallest face-connected
//! part of the node's voxels that the plane crosses (the paper's implementation counts voxels
//! too, 2.2). Three readings are ours and differ from the paper's text:
//!
//! - **Smoothing.** The paper fits a cubic uniform B-spline to the samples of f (2.2,
//!   Fig. 4c). We take the uniform cubic B-spline whose control points are the samples and
//!   evaluate it at the knots, which is the three-tap filter `(f[j-1] + 4 f[j] + f[j+1]) / 6`
//!   (ends clamped): no fitting is solved for. It approximates rather than interpolates, which
//!   is what removes voxel noise.
//! - **Jump.** The paper measures the jump at a local minimum against "the local maximum point
//!   near to it". We measure it against the lower of the two highest maxima on either side:
//!   a part boundary is a narrowing with a larger part on each side, and the lower side bounds
//!   how deep the narrowing really is (with the nearer maximum only, a small ripple next to a
//!   minimum would hide a deep dip). Minima at the ends of an axis are tapers, not narrowings,
//!   and are not split at; jumps under `min_jump` of max f are noise (the paper gives no
//!   threshold).
//! - **T1.** The paper has `T1 = min f / max f`. We take the minimum over the interior minima
//!   of f only (the narrowings), 1 when there is none, on each of the three axes, and T1 is the
//!   smallest of the three. Over all samples, min f is near zero at the rounded ends of almost
//!   every part, so T1 would never pass `eta`; along the longest axis alone, the gap between
//!   two legs would never show. Every dip counts for T1 (no `min_jump`), where a cut there
//!   would leave enough voxels on each side (`min_share`), as for the split.

use super::cells::Context;
use super::{Outcome, SplitRule, TreeParams};
use crate::obb::Obb;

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
pub(crate) fn narrowing_ratio(g: &[f64], min_jump: f64, cuttable: &[bool]) -> f64 {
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
pub(crate) fn biggest_jump(g: &[f64], min_jump: f64, cuttable: &[bool]) -> Option<(usize, f64)> {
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
}
