//! The shrink flow (ours): its rounds, and the rules that keep a later round or choose the flow's
//! cage over its baseline's. The editor makes each round ([`Editor::shrink_round`]); this module
//! decides which cage stays.

use super::editor::Editor;
use super::ImproveError;
use crate::ffi::{bridge, Interrupt};
use serde::{Deserialize, Serialize};

/// The shrink flow's settings, all ours; each default is a judgement or a measurement on the
/// catalogue (docs/tuning.md), not a value fitted to one mesh.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShrinkParams {
    /// No move of the flow gives a triangle an angle under this, in degrees, unless the
    /// triangles around the vertex already had a smaller one; the keep rules hold the cages to
    /// it. Range [0, 60). Default 15 (triangles clean enough to edit, tetrahedralize and
    /// deform).
    pub quality_angle_deg: f64,
    /// The flow's cage is measured against the moves of [`super::Tightening::Moves`] made from
    /// the same start; whether those rebalance. Default true (`--no-rebalance` turns it off).
    pub baseline_rebalance: bool,
    /// The first round refines the cage to this many times its vertex count before it shrinks
    /// and simplifies it back. Range [1, inf). Default 2.
    pub refine: f64,
    /// Most sweeps of the flow over the vertices in a round. Default 40 (a bound: the gain rule
    /// stops the flow first on the catalogue).
    pub sweeps: u32,
    /// The flow stops when a sweep removes less than this fraction of the cage's volume, and a
    /// vertex that could gain less than this fraction of the volume per vertex (its room times
    /// the gradient's length) is not tried. Range (0, 1). Default 0.006 (against 0.003: volume
    /// ratios 0.3% larger, the improvement 20% faster; 0.012: 0.9% larger, 28% faster).
    pub min_gain: f64,
    /// Rounds after the first: the cage is refined again (to `round_refine` times its count),
    /// shrunk, simplified back and cleaned as in the first; a round is kept only as
    /// [`KeepRule::keeps_round`] says, and the rounds stop at one that is not kept or that gains
    /// under `round_gain`. Default 3 (0 is faster and looser).
    pub rounds: u32,
    /// The later rounds refine the cage to this many times its count. Range [1, inf). Default
    /// 1.5 (1.5 and 2 gave the same cages within the flow's spread; 1.5 is cheaper).
    pub round_refine: f64,
    /// A round that removes less than this fraction of the volume is the last. Range [0, 1).
    /// Default 0.02.
    pub round_gain: f64,
    /// The flow's faces keep this fraction of the tightening's floor from the model's vertices
    /// (or a point cloud's points). Range [0, 1]. Default 0.001 (a face that grazes a model
    /// vertex passes the exact inside test, but Green coordinates' inside test, at 1e-10 of the
    /// diagonal, takes the vertex as on the cage; 0.01 made the flow slower and its cages 2%
    /// larger).
    pub face_clearance: f64,
    /// A slide (a move down the gradient within the plane of a face of the vertex's fan) is
    /// tried only if it removes volume at this fraction of the gradient's rate or more. Range
    /// [0, 1). Default 0.1 (a slide nearly across the gradient is not worth a guard call).
    pub slide_min_rate: f64,
    /// How much more volume (a fraction) a cage whose triangles all keep the angle rule may
    /// have and still be kept over one that breaks it, by a later round or against the
    /// baseline. Range [0, inf). Default 0.1 (a judgement: a tenth more volume for clean
    /// triangles; where the rule can be kept only by growing many times, as around two spheres
    /// far apart in one box of 8 vertices, the smaller cage stays).
    pub clean_volume_cost: f64,
    /// Most rounds of flips, relaxation and trades for the angles at the end of a round, each
    /// followed by the flow. Default 3.
    pub angle_repair_rounds: u32,
    /// The flow's first step at a vertex, a fraction of its room above the floor: where the
    /// guard refuses even this, the longer steps are not tried. Range (0, 1]. Default 1/8.
    pub first_step: f64,
    /// The flow's longer steps, fractions of the room, tried longest first where the first step
    /// was accepted. Each in (0, 1]. Default 1, 1/2, 1/4.
    pub longer_steps: Vec<f64>,
    /// The relaxation's tries for a vertex under the angle rule, in turn until the guard
    /// accepts one: (the fraction of the way toward the centre of its neighbours, the lift
    /// outward along the volume gradient in units of that way). Default (1, 0), (1/2, 0),
    /// (1/4, 0), (1, 1/2), (1/2, 1/2), (1/4, 1/2), (1/8, 1/2): a vertex whose faces would cut
    /// the model on the way may still go part of it, or a little outward.
    pub relax_tries: Vec<(f64, f64)>,
    /// Where a collapse may put the merged vertex besides the end and the midpoint: these
    /// fractions of the edge's length above the midpoint, along the ends' outward normal (a
    /// collapse that clears the model by adding volume, for the flow to take back). Each
    /// finite and positive. Default 1/4, 1/2.
    pub collapse_lifts: Vec<f64>,
    /// The passes of the least-volume collapses back to the count, in turn while the cage is
    /// above it. Default: the end and the midpoint under the angle rule; all placements under
    /// it; all placements with no angle rule (the count is the user's to choose).
    pub collapse_passes: Vec<CollapsePass>,
}

/// One pass of the least-volume collapses ([`ShrinkParams::collapse_passes`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollapsePass {
    /// Whether the collapses keep the angle rule (`quality_angle_deg`).
    pub angle_rule: bool,
    /// The placements tried per edge: 1 the end, 2 also the midpoint, more also the
    /// [`ShrinkParams::collapse_lifts`] in order. Range [1, 2 + lifts].
    pub placements: u32,
}

impl Default for ShrinkParams {
    fn default() -> Self {
        ShrinkParams {
            quality_angle_deg: 15.0,
            baseline_rebalance: true,
            refine: 2.0,
            sweeps: 40,
            min_gain: 6e-3,
            rounds: 3,
            round_refine: 1.5,
            round_gain: 0.02,
            face_clearance: 0.001,
            slide_min_rate: 0.1,
            clean_volume_cost: 0.1,
            angle_repair_rounds: 3,
            first_step: 0.125,
            longer_steps: vec![1.0, 0.5, 0.25],
            relax_tries: vec![
                (1.0, 0.0),
                (0.5, 0.0),
                (0.25, 0.0),
                (1.0, 0.5),
                (0.5, 0.5),
                (0.25, 0.5),
                (0.125, 0.5),
            ],
            collapse_lifts: vec![0.25, 0.5],
            collapse_passes: vec![
                CollapsePass {
                    angle_rule: true,
                    placements: 2,
                },
                CollapsePass {
                    angle_rule: true,
                    placements: 4,
                },
                CollapsePass {
                    angle_rule: false,
                    placements: 4,
                },
            ],
        }
    }
}

impl ShrinkParams {
    /// The first setting out of its range, as (name, value, range).
    pub(crate) fn out_of_range(&self) -> Option<(&'static str, f64, &'static str)> {
        let fraction = |x: f64| x > 0.0 && x <= 1.0;
        let lifts = self.collapse_lifts.len() as u32;
        let checks: [(&'static str, f64, bool, &'static str); 11] = [
            (
                "quality angle",
                self.quality_angle_deg,
                self.quality_angle_deg >= 0.0 && self.quality_angle_deg < 60.0,
                "[0, 60)",
            ),
            ("shrink refine", self.refine, self.refine >= 1.0, "[1, inf)"),
            (
                "shrink min gain",
                self.min_gain,
                self.min_gain > 0.0 && self.min_gain < 1.0,
                "(0, 1)",
            ),
            (
                "shrink round refine",
                self.round_refine,
                self.round_refine >= 1.0,
                "[1, inf)",
            ),
            (
                "shrink round gain",
                self.round_gain,
                self.round_gain >= 0.0 && self.round_gain < 1.0,
                "[0, 1)",
            ),
            (
                "shrink face clearance",
                self.face_clearance,
                (0.0..=1.0).contains(&self.face_clearance),
                "[0, 1]",
            ),
            (
                "shrink slide rate",
                self.slide_min_rate,
                self.slide_min_rate >= 0.0 && self.slide_min_rate < 1.0,
                "[0, 1)",
            ),
            (
                "clean volume cost",
                self.clean_volume_cost,
                self.clean_volume_cost >= 0.0 && self.clean_volume_cost.is_finite(),
                "[0, inf)",
            ),
            (
                "shrink first step",
                self.first_step,
                fraction(self.first_step),
                "(0, 1]",
            ),
            (
                "shrink longer step",
                self.longer_steps
                    .iter()
                    .copied()
                    .find(|&x| !fraction(x))
                    .unwrap_or(1.0),
                self.longer_steps.iter().all(|&x| fraction(x)),
                "(0, 1]",
            ),
            (
                "collapse lift",
                self.collapse_lifts
                    .iter()
                    .copied()
                    .find(|&x| !(x > 0.0 && x.is_finite()))
                    .unwrap_or(1.0),
                self.collapse_lifts
                    .iter()
                    .all(|&x| x > 0.0 && x.is_finite()),
                "(0, inf)",
            ),
        ];
        if let Some(&(name, value, _, range)) = checks.iter().find(|c| !c.2) {
            return Some((name, value, range));
        }
        if let Some(&(step, lift)) = self
            .relax_tries
            .iter()
            .find(|(s, l)| !(s.is_finite() && l.is_finite()))
        {
            let bad = if step.is_finite() { lift } else { step };
            return Some(("relaxation try", bad, "finite"));
        }
        self.collapse_passes
            .iter()
            .find(|p| p.placements < 1 || p.placements > 2 + lifts)
            .map(|p| {
                (
                    "collapse pass placements",
                    p.placements as f64,
                    "[1, 2 + collapse lifts]",
                )
            })
    }
}

/// A cage as the keep rules see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Candidate {
    pub(crate) vertices: u32,
    pub(crate) volume: f64,
    pub(crate) min_angle_deg: f64,
}

impl Candidate {
    /// The editor's cage as it is.
    pub(crate) fn of(editor: &Editor) -> Result<Candidate, String> {
        Ok(Candidate {
            vertices: editor.vertex_count()?,
            volume: editor.volume()?,
            min_angle_deg: editor.quality()?.min_angle_deg,
        })
    }
}

/// What the keep rules hold a cage to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct KeepRule {
    /// The count the flow simplifies to: at most this many vertices.
    pub(crate) target: u32,
    /// The least count asked for (0: none).
    pub(crate) min_vertices: u32,
    /// The angle rule: every triangle's smallest angle at least this, in degrees.
    pub(crate) quality_angle_deg: f64,
    /// As [`ShrinkParams::clean_volume_cost`].
    pub(crate) clean_volume_cost: f64,
}

/// Which cage the shrink flow kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kept {
    /// The flow's.
    Flow,
    /// The baseline's: the moves of the release before the flow (tighten, refine, rebalance),
    /// made from the same start.
    Baseline,
}

/// Why the keep rule chose as it did, the first that decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Why {
    /// The flow's cage has no finite volume.
    NotFinite,
    /// Only one of the two has the count (at most the target, and at least the minimum
    /// wherever the other reached it).
    Count,
    /// Only one keeps the angle rule, at most `clean_volume_cost` more volume than the other.
    AngleRule,
    /// Less volume.
    Volume,
}

/// The flow's cage or the baseline's, and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Choice {
    /// The cage kept.
    pub cage: Kept,
    /// The rule that decided.
    pub why: Why,
}

impl KeepRule {
    /// Whether a smallest angle of `degrees` keeps the angle rule, to within the rounding of
    /// its measure.
    pub(crate) fn keeps_angles(&self, degrees: f64) -> bool {
        degrees >= self.quality_angle_deg - 1e-9
    }

    /// Whether `after` has the count and less volume than `before`.
    fn gained(&self, before: &Candidate, after: &Candidate) -> bool {
        after.volume < before.volume && after.vertices <= self.target
    }

    /// The smallest angle a later round from `before` must keep: no new angle under the rule.
    fn round_angle(&self, before: &Candidate) -> f64 {
        before.min_angle_deg.min(self.quality_angle_deg)
    }

    /// Whether a later round that went from `before` to `after` gained at the count but left an
    /// angle under the rule, so that it is run again with only the splits that keep the angles
    /// (its midpoint splits thin the triangles beside them, and the collapses back and the
    /// repairs do not always mend that).
    pub(crate) fn reruns_round(&self, before: &Candidate, after: &Candidate) -> bool {
        self.gained(before, after) && after.min_angle_deg < self.round_angle(before)
    }

    /// Whether a later round that went from `before` to `after` is kept: it lost volume, kept
    /// the count and lost no angle under the rule; or it kept the count and mended the rule
    /// where the cage broke it, at most `clean_volume_cost` more volume (clean triangles before
    /// volume, as in [`keep`]).
    pub(crate) fn keeps_round(&self, before: &Candidate, after: &Candidate) -> bool {
        let mended = !self.keeps_angles(before.min_angle_deg)
            && self.keeps_angles(after.min_angle_deg)
            && after.vertices <= self.target
            && after.volume <= (1.0 + self.clean_volume_cost) * before.volume;
        (self.gained(before, after) && after.min_angle_deg >= self.round_angle(before)) || mended
    }

    /// Whether a cage of `k` vertices has the count, the other having `other`: at most the
    /// target, and at least the minimum wherever the other reached it.
    fn counted(&self, k: u32, other: u32) -> bool {
        k <= self.target && (k >= self.min_vertices || other < self.min_vertices)
    }
}

/// The flow's cage or the baseline's: the flow's where it has the count and the baseline's has
/// not (or the other way round); else, where only one keeps the angle rule at most
/// `clean_volume_cost` more volume than the other, that one (clean triangles before volume: an
/// angle under the rule is what the flow is there to mend); else the one with less volume. A
/// flow cage of no finite volume is never kept.
pub(crate) fn keep(flow: &Candidate, baseline: &Candidate, rule: &KeepRule) -> Choice {
    let choice = |flows: bool, why| Choice {
        cage: if flows { Kept::Flow } else { Kept::Baseline },
        why,
    };
    if !flow.volume.is_finite() {
        return choice(false, Why::NotFinite);
    }
    let has_count = rule.counted(flow.vertices, baseline.vertices);
    let baseline_has_count = rule.counted(baseline.vertices, flow.vertices);
    if has_count != baseline_has_count {
        return choice(has_count, Why::Count);
    }
    let clean = rule.keeps_angles(flow.min_angle_deg);
    let baseline_clean = rule.keeps_angles(baseline.min_angle_deg);
    let cost = 1.0 + rule.clean_volume_cost;
    let by_angles = clean != baseline_clean
        && if clean {
            flow.volume <= cost * baseline.volume
        } else {
            baseline.volume <= cost * flow.volume
        };
    if by_angles {
        return choice(clean, Why::AngleRule);
    }
    choice(flow.volume < baseline.volume, Why::Volume)
}

/// What the shrink flow did beyond the editor's counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Shrunk {
    /// Later rounds in the cage kept (0 where the baseline's was kept).
    pub(crate) later_rounds_kept: usize,
    /// Of those, the rounds run again with angle-keeping splits.
    pub(crate) later_rounds_rerun: usize,
    /// The flow's cage or the baseline's, and why.
    pub(crate) choice: Choice,
}

/// The shrink flow on `editor`'s cage at `rule.target` vertices: the first round (refining to
/// `params.refine` times the count) with the baseline (`baseline_steps` on a copy of the cage,
/// beside the round's collapses), up to `params.rounds` later rounds each kept by
/// [`KeepRule::keeps_round`], then the flow's cage or the baseline's as [`keep`] says.
/// `face_clearance` is the clearance of the flow's faces in model units; `interrupt` is
/// checked before each round and in the C++ loops.
pub(crate) fn shrink(
    editor: &mut Editor,
    baseline_steps: &[bridge::ImproveStep],
    params: &ShrinkParams,
    rule: &KeepRule,
    face_clearance: f64,
    interrupt: &Interrupt,
) -> Result<Shrunk, ImproveError> {
    let check = || match interrupt.requested() {
        true => Err(ImproveError::Cancelled),
        false => Ok(()),
    };
    let round = |refine: f64, keep_angles: bool| bridge::RoundParams {
        count: rule.target,
        refine,
        keep_angles,
        angle_repair_rounds: params.angle_repair_rounds,
        face_clearance,
    };
    check()?;
    let mut baseline = editor.fresh_copy()?;
    editor.shrink_round_beside(
        &round(params.refine, false),
        &mut baseline,
        baseline_steps,
        interrupt,
    )?;
    let mut shrunk = Shrunk {
        later_rounds_kept: 0,
        later_rounds_rerun: 0,
        choice: Choice {
            cage: Kept::Flow,
            why: Why::Volume,
        },
    };
    for _ in 0..params.rounds {
        check()?;
        let start = editor.snapshot()?;
        let before = Candidate::of(editor)?;
        editor.shrink_round(&round(params.round_refine, false), interrupt)?;
        let mut after = Candidate::of(editor)?;
        let rerun = rule.reruns_round(&before, &after);
        if rerun {
            check()?;
            editor.restore(&start)?;
            editor.shrink_round(&round(params.round_refine, true), interrupt)?;
            after = Candidate::of(editor)?;
        }
        if !rule.keeps_round(&before, &after) {
            editor.restore(&start)?;
            break;
        }
        shrunk.later_rounds_kept += 1;
        shrunk.later_rounds_rerun += usize::from(rerun);
        if after.volume > (1.0 - params.round_gain) * before.volume {
            break;
        }
    }
    shrunk.choice = keep(&Candidate::of(editor)?, &Candidate::of(&baseline)?, rule);
    if shrunk.choice.cage == Kept::Baseline {
        editor.restore(&baseline.snapshot()?)?;
        shrunk.later_rounds_kept = 0;
        shrunk.later_rounds_rerun = 0;
    }
    Ok(shrunk)
}

#[cfg(test)]
mod tests {
    use super::*;

    const RULE: KeepRule = KeepRule {
        target: 40,
        min_vertices: 0,
        quality_angle_deg: 15.0,
        clean_volume_cost: 0.1,
    };

    fn cage(vertices: u32, volume: f64, min_angle_deg: f64) -> Candidate {
        Candidate {
            vertices,
            volume,
            min_angle_deg,
        }
    }

    fn chose(flow: Candidate, baseline: Candidate, rule: &KeepRule) -> (Kept, Why) {
        let c = keep(&flow, &baseline, rule);
        (c.cage, c.why)
    }

    #[test]
    fn the_smaller_clean_cage_is_kept() {
        let (flow, baseline) = (cage(40, 1.0, 15.2), cage(40, 1.2, 16.0));
        assert_eq!(chose(flow, baseline, &RULE), (Kept::Flow, Why::Volume));
        assert_eq!(chose(baseline, flow, &RULE), (Kept::Baseline, Why::Volume));
    }

    #[test]
    fn the_count_comes_before_volume_and_angles() {
        // The baseline misses the budget (52 > 40): the flow's wins, however large.
        let (flow, baseline) = (cage(40, 12.5, 15.0), cage(52, 11.5, 4.2));
        assert_eq!(chose(flow, baseline, &RULE), (Kept::Flow, Why::Count));
        // Where neither has the count they are compared as two that have it.
        let (flow, baseline) = (cage(46, 10.9, 15.0), cage(52, 11.5, 4.2));
        assert_eq!(chose(flow, baseline, &RULE), (Kept::Flow, Why::AngleRule));
        // A minimum count the baseline reached and the flow did not.
        let floor = KeepRule {
            min_vertices: 30,
            ..RULE
        };
        let (flow, baseline) = (cage(28, 1.0, 20.0), cage(30, 2.0, 20.0));
        assert_eq!(chose(flow, baseline, &floor), (Kept::Baseline, Why::Count));
    }

    #[test]
    fn clean_triangles_are_worth_at_most_a_tenth_more_volume() {
        // The eight at 16: 15.2 deg at 2.25 against 6.5 deg at 2.22.
        let (flow, baseline) = (cage(16, 2.247, 15.2), cage(16, 2.215, 6.5));
        assert_eq!(chose(flow, baseline, &RULE), (Kept::Flow, Why::AngleRule));
        // At 105 times the volume the smaller cage stays.
        let (flow, baseline) = (cage(8, 105.0, 16.0), cage(8, 1.0, 10.0));
        assert_eq!(chose(flow, baseline, &RULE), (Kept::Baseline, Why::Volume));
        // The bound holds both ways, and at exactly a tenth more.
        let (flow, baseline) = (cage(16, 1.0, 10.0), cage(16, 1.1, 15.0));
        assert_eq!(
            chose(flow, baseline, &RULE),
            (Kept::Baseline, Why::AngleRule)
        );
        let (flow, baseline) = (cage(16, 1.0, 10.0), cage(16, 1.11, 15.0));
        assert_eq!(chose(flow, baseline, &RULE), (Kept::Flow, Why::Volume));
        // The rule is read to within 1e-9 degrees of its measure.
        let (flow, baseline) = (cage(16, 1.05, 15.0 - 1e-10), cage(16, 1.0, 14.0));
        assert_eq!(chose(flow, baseline, &RULE), (Kept::Flow, Why::AngleRule));
    }

    #[test]
    fn a_flow_cage_of_no_finite_volume_is_never_kept() {
        for volume in [f64::NAN, f64::INFINITY] {
            let (flow, baseline) = (cage(40, volume, 20.0), cage(60, 1.0, 1.0));
            assert_eq!(
                chose(flow, baseline, &RULE),
                (Kept::Baseline, Why::NotFinite)
            );
        }
    }

    #[test]
    fn a_later_round_is_kept_for_volume_without_a_new_bad_angle_or_for_mending_the_rule() {
        let before = cage(40, 1.0, 16.0);
        // Less volume, the count, no angle under the rule: kept.
        assert!(RULE.keeps_round(&before, &cage(40, 0.9, 15.5)));
        // Less volume but a new angle under the rule: not kept, and run again.
        let thin = cage(40, 0.9, 14.0);
        assert!(!RULE.keeps_round(&before, &thin));
        assert!(RULE.reruns_round(&before, &thin));
        // Over the count: not kept, not run again.
        assert!(!RULE.keeps_round(&before, &cage(41, 0.9, 16.0)));
        assert!(!RULE.reruns_round(&before, &cage(41, 0.9, 14.0)));
        // A cage under the rule may lose no more of its smallest angle...
        let bad = cage(40, 1.0, 12.0);
        assert!(!RULE.keeps_round(&bad, &cage(40, 0.9, 11.0)));
        assert!(RULE.keeps_round(&bad, &cage(40, 0.9, 12.0)));
        // ... and is mended at up to a tenth more volume, not more.
        assert!(RULE.keeps_round(&bad, &cage(40, 1.1, 15.0)));
        assert!(!RULE.keeps_round(&bad, &cage(40, 1.11, 15.0)));
    }

    #[test]
    fn the_defaults_are_in_range_and_a_bad_setting_is_named() {
        assert_eq!(ShrinkParams::default().out_of_range(), None);
        let bad = ShrinkParams {
            collapse_passes: vec![CollapsePass {
                angle_rule: true,
                placements: 5,
            }],
            ..ShrinkParams::default()
        };
        assert_eq!(
            bad.out_of_range().map(|b| b.0),
            Some("collapse pass placements")
        );
        let bad = ShrinkParams {
            longer_steps: vec![1.0, 0.0],
            ..ShrinkParams::default()
        };
        assert_eq!(
            bad.out_of_range(),
            Some(("shrink longer step", 0.0, "(0, 1]"))
        );
        let bad = ShrinkParams {
            relax_tries: vec![(0.5, f64::NAN)],
            ..ShrinkParams::default()
        };
        assert_eq!(bad.out_of_range().map(|b| b.0), Some("relaxation try"));
    }
}
