//! Mesh improvement of the cage: the paper's three operations of 2.5 (cap splits, needle
//! collapses, edge flips at high-valence vertices) and this project's additions (short-edge
//! collapses, a vertex budget, tightening toward the model, refinement, rebalancing). The
//! operations run in C++ with OpenMesh, in the order of `schedule`, each guarded by the exact
//! checks of [`crate::stages::verify`] and undone when they fail.

mod editor;
pub mod shrink;

use crate::ffi::{bridge, Interrupt};
use crate::mesh::Mesh;
use crate::stages::model::ModelContext;
use editor::Editor;
use serde::{Deserialize, Serialize};
pub use shrink::{Choice, CollapsePass, Kept, ShrinkParams, Why};
use thiserror::Error;

/// Parameters of the mesh improvement. The first group is the paper's (2.5), with its values;
/// the second is this project's, each with why it was added (figures measured on Homer and the
/// dino, docs/tuning.md and docs/method.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImproveParams {
    /// Improve at all. Default true; `--no-improve` turns it off.
    pub enabled: bool,

    // The paper's operations (2.5).
    /// A triangle with an angle above this is a cap, in degrees. Range (90, 180). Default 160,
    /// the paper's 8/9 pi.
    pub cap_angle_deg: f64,
    /// A triangle whose shortest edge is below this fraction of its longest is a needle.
    /// Range (0, 1). Default 0.2, the paper's.
    pub needle_ratio: f64,
    /// Vertices of higher valence get edge flips. Default 8, the paper's.
    pub max_valence: u32,
    /// Angles below this at high-valence vertices are flipped away, in degrees. Range (0, 60].
    /// Default 20, the paper's.
    pub flip_angle_deg: f64,
    /// Sweeps over the mesh per operation, each until one changes nothing. Default 3 (ours: the
    /// paper does not say how often; on Homer one sweep leaves 63 vertices and a volume ratio
    /// of 2.47, three leave 55 and 2.19). The paper's cap splits ([`CapRemoval::PaperSplit`],
    /// [`CapRemoval::PaperSplitNeedles`]) sweep once whatever this says, and the needle step
    /// sweeps as `needle_sweeps` says. [`ImproveParams::paper`] takes 1.
    pub passes: u32,
    /// How a cap is removed. Default [`CapRemoval::Ours`]; [`ImproveParams::paper`] takes
    /// [`CapRemoval::PaperSplitNeedles`].
    pub cap_removal: CapRemoval,
    /// What decides whether a needle collapse is tried before the guard. Default
    /// [`NeedleTest::Guard`]; [`ImproveParams::paper`] takes [`NeedleTest::PaperPurpose`].
    pub needle_test: NeedleTest,
    /// How many sweeps the needle step makes. Default [`NeedleSweeps::Passes`];
    /// [`ImproveParams::paper`] takes [`NeedleSweeps::UntilNoneCollapses`].
    pub needle_sweeps: NeedleSweeps,
    /// Remove caps once more after the high-valence flips (step 3 of the schedule). Default
    /// true (ours: the collapses and flips make caps that would stay otherwise); false in
    /// [`ImproveParams::paper`], as the paper runs caps, needles and flips once each (2.5).
    pub final_cap_sweep: bool,

    // Ours: each goes through the same rules and guards as the paper's operations.
    /// Edges shorter than this fraction of the model's initial box diagonal are collapsed,
    /// shortest first. Range [0, 1); 0 turns it off. Default 0.06 (ours: the paper's three
    /// operations leave Homer with 105 vertices, this takes it to 55 at the same max scaled
    /// distance, 0.1295).
    pub short_edge_of_diagonal: f64,
    /// A vertex budget: after the short edges, the shortest edges left are collapsed until the
    /// cage has at most this many vertices, or the guards refuse every collapse left (then the
    /// cage keeps more). At least 4. Default none (ours: a cage of the size an artist or a
    /// deformation method asks for).
    pub max_vertices: Option<u32>,
    /// Refinement to a size: while the cage has fewer vertices than this, the vertex farthest
    /// from the model has an edge split at its midpoint and both are moved toward the model;
    /// splits that let neither move are undone (then the cage keeps fewer). Needs the
    /// tightening. At least 4 and at most `max_vertices`. Default none (ours).
    pub min_vertices: Option<u32>,
    /// No vertex is moved nearer to the model than this fraction of the initial box diagonal,
    /// nor nearer than `VerifyParams::min_clearance_model_units`. Range [0, 1). Default 0.01
    /// (ours: room between cage and model for deformation methods; 0.02 gives Homer a volume
    /// ratio of 2.27 instead of 2.19).
    pub tighten_gap_of_diagonal: f64,
    /// How the cage is moved toward the model after the collapses: not at all, by our moves of
    /// the release before the shrink flow, or by the shrink flow. Default
    /// [`Tightening::Shrink`] with [`ShrinkParams::default`]; [`ImproveParams::paper`] takes
    /// [`Tightening::Off`].
    pub tightening: Tightening,
}

/// How the improvement moves the cage toward the model (ours, all of it: the paper stops at
/// the clean-up of 2.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(rename_all = "snake_case")]
pub enum Tightening {
    /// No moves: the cage stays where the union and the clean-up left it (`--no-tighten`;
    /// Homer's volume ratio 3.45 against 2.19 with [`Tightening::Moves`], at the same 55
    /// vertices). A minimum vertex count is refused, as it refines by moving.
    Off,
    /// The moves of our release before the shrink flow (`--no-shrink`): vertices moved toward
    /// the model, farthest first; then, with a minimum count, splits at the vertex farthest
    /// from the model, both ends moved toward it; then, with `rebalance`, at the count reached
    /// (or the budget) a split where the cage is loosest paid for by a collapse of the
    /// shortest edge elsewhere, while that lets the split vertex move nearer (the dino's max
    /// scaled distance 0.124 against 0.050 at the same 91 vertices; `--no-rebalance` turns it
    /// off).
    Moves {
        /// Spend the count where the cage is loosest.
        rebalance: bool,
    },
    /// The shrink flow (the default): the cage is refined to a few times its vertex count,
    /// every vertex in turn moves down the gradient of the cage's volume (or toward its nearest
    /// model point) by the largest step the guard accepts, never nearer to the model than the
    /// floor, the edges whose collapse adds the least volume are collapsed back to the count,
    /// and the flow runs again, with flips and tangential relaxation for the angles; then the
    /// later rounds. Its cage is measured against [`Tightening::Moves`] made from the same
    /// start (its baseline, with [`ShrinkParams::baseline_rebalance`]), and the better kept
    /// ([`Choice`]).
    Shrink(ShrinkParams),
}

impl Tightening {
    /// These moves without the rebalancing (`--no-rebalance`): of the moves, or of the shrink
    /// flow's baseline.
    pub fn without_rebalance(self) -> Tightening {
        match self {
            Tightening::Moves { .. } => Tightening::Moves { rebalance: false },
            Tightening::Shrink(s) => Tightening::Shrink(ShrinkParams {
                baseline_rebalance: false,
                ..s
            }),
            Tightening::Off => Tightening::Off,
        }
    }

    /// These moves without the shrink flow (`--no-shrink`): its baseline's moves in its place.
    pub fn without_shrink(self) -> Tightening {
        match self {
            Tightening::Shrink(s) => Tightening::Moves {
                rebalance: s.baseline_rebalance,
            },
            other => other,
        }
    }

    /// The shrink flow's settings, where it runs.
    pub fn shrink(&self) -> Option<&ShrinkParams> {
        match self {
            Tightening::Shrink(s) => Some(s),
            _ => None,
        }
    }

    /// The shrink flow's settings to change, where it runs.
    pub fn shrink_mut(&mut self) -> Option<&mut ShrinkParams> {
        match self {
            Tightening::Shrink(s) => Some(s),
            _ => None,
        }
    }

    /// Whether the moves (or the shrink flow's baseline) rebalance.
    fn rebalances(&self) -> bool {
        match self {
            Tightening::Off => false,
            Tightening::Moves { rebalance } => *rebalance,
            Tightening::Shrink(s) => s.baseline_rebalance,
        }
    }
}

/// How the cap step removes a cap triangle ABC, its largest angle at C over the edge AB, ABD
/// the triangle across AB (2.5, Fig. 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum CapRemoval {
    /// Ours: flip AB where that removes the cap; else split AB at its midpoint O and collapse O
    /// into C; else, as last resorts, collapse C into A, B or any neighbour, or split AB at the
    /// foot of C. A split alone is not kept: with C off the middle of AB, a half is a cap again.
    #[cfg_attr(
        feature = "cli",
        value(help = "Flip, else split and collapse, else last resorts [ours]")
    )]
    Ours,
    /// The paper's: "we split the triangles ABC and ABD by linking two edges DO and CO, where O
    /// is the middle point of the edge AB. The new triangles ACO and BCO are taken as two
    /// needle triangles, handled in the next step." Each edge opposite a cap is split at its
    /// midpoint, nothing else; one sweep over the caps there are when the step starts (a half
    /// that is a cap again is not split again: the paper splits each cap once). The surface is
    /// unchanged; the guard still checks each split. The halves go to the needle step only if
    /// they are needles by `needle_ratio`: with the apex C off the middle of AB they are not
    /// (ACO is a cap again), and they stay.
    #[cfg_attr(
        feature = "cli",
        value(help = "Split the opposite edge at its midpoint, nothing else [paper 2.5]")
    )]
    PaperSplit,
    /// The same split, with "taken as two needle triangles" read as it says: the next needle
    /// step takes the two halves ACO and BCO beside each new edge CO as needles, whatever their
    /// edge ratio, before its sweep over the other needles (each half's shortest edge collapsed
    /// as `needle_test` decides). On Homer in the paper profile this leaves 80 cage vertices
    /// where [`CapRemoval::PaperSplit`] leaves 86, with [`NeedleTest::PaperPurpose`] (see
    /// docs/paper-profile.md).
    #[cfg_attr(
        feature = "cli",
        value(help = "That split; the needle step takes both halves as needles [paper 2.5]")
    )]
    PaperSplitNeedles,
}

/// What decides a needle collapse, before the exact guard, which runs in both (2.5, Fig. 7).
/// The needle ABC has its smallest angle at A; BC is collapsed, B into C or else C into B,
/// never joining two corners of one solid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum NeedleTest {
    /// Ours: the guard alone, with two rules of ours: the collapse makes no cap and leaves no
    /// vertex above the valence limit that was not there.
    #[cfg_attr(
        feature = "cli",
        value(help = "The guard, no new cap, no new high valence [ours]")
    )]
    Guard,
    /// The paper's: "if the fixed point lies outside all the newly generated triangles, then
    /// the new cage does not intersect the mesh, the vertex merging is valid"; Fig. 7: valid
    /// when the new faces are outside the original coarse cage. Read exactly: moving C onto
    /// the fixed B is valid when B lies on or outside the plane of every face around C that
    /// does not contain B (`CGAL::orientation` on the outward faces), so the collapse only
    /// adds volume. This replaces our two rules; the guard (no model contact, no
    /// self-intersection, probes inside) still runs after it. Strict: where two boxes cross,
    /// every collapse along their crossing edge shaves a sliver off one box, so this refuses
    /// nearly all collapses between crossing vertices (on Homer in the paper profile, 110 to
    /// 113 cage vertices are left, against 80 with [`NeedleTest::PaperPurpose`]).
    #[cfg_attr(
        feature = "cli",
        value(help = "Only collapses whose new faces lie outside the cage [paper 2.5]")
    )]
    PaperOutside,
    /// The paper's sentence read on the surface: "the fixed point lies outside all the newly
    /// generated triangles" as B covered by none of the faces that C's move makes, i.e. no face
    /// around C turns over (its normal after the move is within 90 degrees of its normal
    /// before); Fig. 7(c)'s invalid merge folds the new faces inward. Then the guard.
    #[cfg_attr(
        feature = "cli",
        value(help = "Only collapses that turn no face over [paper 2.5]")
    )]
    PaperNoFold,
    /// The paper's purpose, checked exactly: "to guarantee the cage after vertex merging does
    /// not intersect the model, we need to perform further testing". The guard alone (no model
    /// contact, no self-intersection, probes inside), without a geometric rule before it and
    /// without our two rules.
    #[cfg_attr(
        feature = "cli",
        value(
            help = "The guard alone: no contact with the model or the cage itself [paper 2.5: what its test is for]"
        )
    )]
    PaperPurpose,
}

/// How many sweeps over the needles the needle step makes (2.5: "we search the needle
/// triangles in the new cage and clean them up"). A collapse can make a needle that an earlier
/// one passed over collapsible, or a new needle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum NeedleSweeps {
    /// Ours: `passes` sweeps, fewer when one collapses nothing, as every operation.
    #[cfg_attr(
        feature = "cli",
        value(help = "As many sweeps as --improve-passes [ours]")
    )]
    Passes,
    /// The paper's "clean them up" read as: sweep until a sweep collapses nothing (each sweep
    /// that collapses removes a vertex, so this ends). The other operations keep `passes`.
    #[cfg_attr(
        feature = "cli",
        value(
            name = "until-none",
            help = "Sweep until a sweep collapses nothing [paper 2.5: \"clean them up\"]"
        )
    )]
    UntilNoneCollapses,
}

impl Default for ImproveParams {
    fn default() -> Self {
        ImproveParams {
            enabled: true,
            cap_angle_deg: 160.0,
            needle_ratio: 0.2,
            max_valence: 8,
            flip_angle_deg: 20.0,
            passes: 3,
            cap_removal: CapRemoval::Ours,
            needle_test: NeedleTest::Guard,
            needle_sweeps: NeedleSweeps::Passes,
            final_cap_sweep: true,
            short_edge_of_diagonal: 0.06,
            max_vertices: None,
            min_vertices: None,
            tighten_gap_of_diagonal: 0.01,
            tightening: Tightening::Shrink(ShrinkParams::default()),
        }
    }
}

impl ImproveParams {
    /// The paper's operations only (2.5), in the readings that came nearest to Table 1 on
    /// Homer (docs/paper-profile.md): caps split at the midpoint, the halves taken as
    /// needles ([`CapRemoval::PaperSplitNeedles`]); needles collapsed where the exact guard
    /// finds no contact with the model or the cage itself, what the paper's test is for
    /// ([`NeedleTest::PaperPurpose`]), swept until none collapses
    /// ([`NeedleSweeps::UntilNoneCollapses`]); caps, needles and flips in that order, the caps
    /// and flips once (one sweep each, no final cap sweep);
    /// no short-edge collapses, no tightening, no rebalancing, no vertex bounds.
    pub fn paper() -> ImproveParams {
        ImproveParams {
            cap_removal: CapRemoval::PaperSplitNeedles,
            needle_test: NeedleTest::PaperPurpose,
            needle_sweeps: NeedleSweeps::UntilNoneCollapses,
            final_cap_sweep: false,
            passes: 1,
            short_edge_of_diagonal: 0.0,
            max_vertices: None,
            min_vertices: None,
            tightening: Tightening::Off,
            ..ImproveParams::default()
        }
    }

    /// These parameters for a slab's cage ([`crate::stages::voxel::Voxels::slab`]): no
    /// tightening, and so no minimum count (it refines by moving). The union of a slab's boxes
    /// lies a cell and a half from the model on both sides, over the floor at the default grid;
    /// the tightening moves vertices to the floor but lets the faces between them come nearer:
    /// the shrink flow brought a face of a single triangle's slab 0.0009 from a corner of the
    /// triangle, against a floor of 0.0128 (ours).
    pub(crate) fn for_slab(&self) -> ImproveParams {
        ImproveParams {
            tightening: Tightening::Off,
            min_vertices: None,
            ..self.clone()
        }
    }

    /// These parameters with the tightening's floor raised to `min_clearance` (model units)
    /// where that is farther than `tighten_gap_of_diagonal`: the tightening then never takes a vertex nearer
    /// than the verification allows. A hair farther (a relative 1e-9), so that rounding in the
    /// distances cannot put a vertex moved to the floor under it. `diagonal` is the length the
    /// gap is a fraction of.
    pub(crate) fn kept_clear(&self, min_clearance: f64, diagonal: f64) -> ImproveParams {
        let clearance = min_clearance * (1.0 + 1e-9) / diagonal;
        let mut params = self.clone();
        if clearance < 1.0 {
            params.tighten_gap_of_diagonal = params.tighten_gap_of_diagonal.max(clearance);
        }
        params
    }
}

/// Bad improvement parameters, or a failure in C++.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ImproveError {
    /// A parameter out of its range.
    #[error("invalid {name} {value}: expected a value in {range}")]
    BadParam {
        /// The parameter, as a user names it.
        name: &'static str,
        /// Its value.
        value: f64,
        /// Its valid range.
        range: &'static str,
    },
    /// Parameters that cannot go together, and what to do.
    #[error("{0}")]
    Conflict(&'static str),
    /// A failure in C++ (a bug, not the input's fault).
    #[error("mesh improvement failed: {0}")]
    Internal(String),
    /// The run's [`crate::Cancel`] token was cancelled between two steps.
    #[error("cancelled")]
    Cancelled,
}

/// The editor's errors are failures in C++.
impl From<String> for ImproveError {
    fn from(message: String) -> ImproveError {
        ImproveError::Internal(message)
    }
}

impl ImproveParams {
    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<(), ImproveError> {
        let check = |name, value: f64, ok: bool, range| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(ImproveError::BadParam { name, value, range })
            }
        };
        check(
            "cap angle",
            self.cap_angle_deg,
            self.cap_angle_deg > 90.0 && self.cap_angle_deg < 180.0,
            "(90, 180)",
        )?;
        check(
            "needle ratio",
            self.needle_ratio,
            self.needle_ratio > 0.0 && self.needle_ratio < 1.0,
            "(0, 1)",
        )?;
        check(
            "flip angle",
            self.flip_angle_deg,
            self.flip_angle_deg > 0.0 && self.flip_angle_deg <= 60.0,
            "(0, 60]",
        )?;
        check(
            "short edge",
            self.short_edge_of_diagonal,
            self.short_edge_of_diagonal >= 0.0 && self.short_edge_of_diagonal < 1.0,
            "[0, 1)",
        )?;
        if let Some(n) = self.max_vertices {
            check("vertex budget", n as f64, n >= 4, "[4, inf)")?;
        }
        if let Some(n) = self.min_vertices {
            check("minimum vertex count", n as f64, n >= 4, "[4, inf)")?;
            if self.tightening == Tightening::Off {
                return Err(ImproveError::Conflict(
                    "a minimum vertex count refines by tightening: drop --no-tighten",
                ));
            }
            if let Some(max) = self.max_vertices {
                check(
                    "minimum vertex count",
                    n as f64,
                    n <= max,
                    "[4, max vertices]",
                )?;
            }
        }
        check(
            "tighten gap",
            self.tighten_gap_of_diagonal,
            self.tighten_gap_of_diagonal >= 0.0 && self.tighten_gap_of_diagonal < 1.0,
            "[0, 1)",
        )?;
        if let Some((name, value, range)) = self.tightening.shrink().and_then(|s| s.out_of_range())
        {
            return Err(ImproveError::BadParam { name, value, range });
        }
        Ok(())
    }
}

/// Triangle quality of a mesh, as the paper counts it (2.5).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Quality {
    /// Vertices of the mesh.
    pub vertices: usize,
    /// Triangles with an angle above the cap angle.
    pub caps: usize,
    /// Triangles whose shortest/longest edge ratio is below the needle ratio.
    pub needles: usize,
    /// Vertices of valence above the maximum.
    pub high_valence: usize,
    /// The largest valence.
    pub max_valence: usize,
    /// Smallest angle of any triangle, in degrees.
    pub min_angle_deg: f64,
}

impl From<&bridge::MeshQuality> for Quality {
    fn from(q: &bridge::MeshQuality) -> Quality {
        Quality {
            vertices: q.vertices,
            caps: q.caps,
            needles: q.needles,
            high_valence: q.high_valence,
            max_valence: q.max_valence,
            min_angle_deg: q.min_angle_deg,
        }
    }
}

/// The steps of a move toward a target (tightening, refinement): the fractions of the distance
/// to the target that the vertex keeps, tried in turn until the guard accepts one (ours: half
/// the way first, then smaller steps where the guard refuses a large one).
const MOVE_KEEPS: [f64; 3] = [0.5, 0.75, 0.9];

/// The tightening and the refinement work on vertices farther from the model than this many
/// floors (`tighten_gap_of_diagonal`): nearer ones have little to gain (ours).
const FAR_GAPS: f64 = 2.0;

/// A cap's last resort splits the opposite edge at the foot of the apex only where the foot is
/// farther than this fraction of the edge from both ends: nearer, the split leaves a needle
/// (ours).
const FOOT_MARGIN: f64 = 0.001;

/// The operations the improvement runs, in order. The paper's three of 2.5 (caps, needles,
/// high-valence flips) come first and last; this project's additions run between them, each
/// only when its parameters ask for it:
///
/// 1. paper: remove caps, collapse needles;
/// 2. ours: collapse short edges, collapse to the vertex budget, then the shrink flow (which
///    also refines to the minimum count); without it (`shrink` false, the method of our
///    releases before it): tighten, refine to the minimum count, rebalance;
/// 3. paper: flip edges at high-valence vertices; ours: then remove the caps the collapses and
///    flips made (`final_cap_sweep`);
/// 4. ours: back to the budget (a cap split adds a vertex; collapses make no cap).
pub(crate) fn schedule(params: &ImproveParams) -> Vec<bridge::ImproveStep> {
    use bridge::ImproveStep as Step;
    let budget = params.max_vertices.is_some();
    let mut steps = vec![Step::RemoveCaps, Step::CollapseNeedles];
    if params.short_edge_of_diagonal > 0.0 {
        steps.push(Step::CollapseShortEdges);
    }
    if budget {
        steps.push(Step::CollapseToBudget);
    }
    match params.tightening {
        Tightening::Off => {}
        Tightening::Moves { .. } => steps.extend(moves(params)),
        Tightening::Shrink(_) => steps.push(Step::Shrink),
    }
    steps.push(Step::FlipHighValence);
    if params.final_cap_sweep {
        steps.push(Step::RemoveCaps);
    }
    if budget {
        steps.push(Step::CollapseToBudget);
    }
    steps
}

/// The moves toward the model of our releases before the shrink flow: tighten, refine to the
/// minimum count, rebalance. They run in its place when it is off, and are its baseline when on
/// (the flow's cage is kept where only it has the count, or only it keeps the angle rule at up
/// to a tenth more volume, or it has less volume unless only the baseline keeps the rule at up
/// to a tenth more).
fn moves(params: &ImproveParams) -> Vec<bridge::ImproveStep> {
    use bridge::ImproveStep as Step;
    let mut steps = vec![Step::Tighten];
    if params.min_vertices.is_some() {
        steps.push(Step::Refine);
    }
    if params.tightening.rebalances() {
        steps.push(Step::Rebalance);
    }
    steps
}

/// What the improvement did.
#[derive(Debug, Clone, Serialize)]
pub struct ImproveReport {
    /// The union's shell, as it came in.
    pub before: Quality,
    /// The improved cage.
    pub after: Quality,
    /// Edge splits kept (caps, refinement, rebalancing).
    pub splits: usize,
    /// Edge collapses kept (caps, needles, short edges, budget, rebalancing).
    pub collapses: usize,
    /// Edge flips kept (caps, high valence).
    pub flips: usize,
    /// Vertices moved toward the model (tightening).
    pub moves: usize,
    /// Splits undone because the cage would have failed a check or a rule.
    pub refused_splits: usize,
    /// Collapses undone, likewise.
    pub refused_collapses: usize,
    /// Flips undone, likewise.
    pub refused_flips: usize,
    /// Moves undone, likewise.
    pub refused_moves: usize,
    /// Later rounds of the shrink flow in the cage (kept for their volume or for mending the
    /// angle rule, and the flow's cage kept over its baseline's; 0 where the flow did not run),
    /// at most `shrink_rounds`.
    pub later_rounds_kept: usize,
    /// Of those, the rounds run again with angle-keeping splits after their first try left an
    /// angle under the rule (ours).
    pub later_rounds_rerun: usize,
    /// Whether the shrink flow ran (it is off with `shrink` or `tighten` off); its cage may
    /// still have been given up for its baseline's.
    pub shrink: bool,
    /// Where the shrink flow ran, which cage it kept, its own or its baseline's, and why (one
    /// per cage joined, each part's; empty where the flow did not run).
    pub kept: Vec<Choice>,
}

/// The improved cage.
#[derive(Debug, Clone)]
pub struct Improved {
    /// The improved cage.
    pub mesh: Mesh,
    /// What was done.
    pub report: ImproveReport,
}

/// Improves `cage` (paper 2.5) without letting it meet `model`, intersect itself or lose a part
/// of `model` from its inside. `vertex_corner_of` gives, per cage vertex, the solid it is a
/// corner of; two corners of one solid are never merged. `diagonal` is the length that
/// [`ImproveParams::short_edge_of_diagonal`] is a fraction of (the diagonal of the model's initial box).
pub fn improve(
    cage: &Mesh,
    vertex_corner_of: &[Option<usize>],
    model: &Mesh,
    params: &ImproveParams,
    diagonal: f64,
) -> Result<Improved, ImproveError> {
    if !(diagonal.is_finite() && diagonal > 0.0) {
        return Err(ImproveError::BadParam {
            name: "diagonal",
            value: diagonal,
            range: "(0, inf)",
        });
    }
    let context = ModelContext::new(model, None, diagonal, 1, None, None)
        .map_err(|e| ImproveError::Internal(e.to_string()))?;
    improve_in(
        cage,
        vertex_corner_of,
        &context,
        params,
        &crate::Execution::default(),
    )
}

/// As [`improve`], against the model's context, the flow on `execution.threads` threads (1 or
/// 2; the cage is the same with either: [`crate::Execution::threads`]), its control checked
/// and told before each step.
pub(crate) fn improve_in(
    cage: &Mesh,
    vertex_corner_of: &[Option<usize>],
    model: &ModelContext,
    params: &ImproveParams,
    execution: &crate::Execution,
) -> Result<Improved, ImproveError> {
    params.validate()?;
    let diagonal = model.diagonal;
    let default_shrink = ShrinkParams::default();
    let shrink = params.tightening.shrink().unwrap_or(&default_shrink);
    let (surface, _) = model.surface.parts().map_err(ImproveError::Internal)?;
    let steps = schedule(params);
    let flows = steps.contains(&bridge::ImproveStep::Shrink);
    let threads = if flows {
        execution.threads.clamp(1, 2)
    } else {
        1
    };
    let control = &execution.control;
    let interrupt = Interrupt(control.cancel.clone());
    // Whatever failed once the run was cancelled failed for that: the C++ throws at its check.
    let internal = |e: String| match interrupt.requested() {
        true => ImproveError::Cancelled,
        false => ImproveError::Internal(e),
    };
    let step_count = steps.len() as f64;
    let editor_params = editor_params(params, shrink, diagonal, threads);
    let mut editor =
        Editor::new(cage, vertex_corner_of, surface, &editor_params).map_err(internal)?;
    let before = editor.quality().map_err(internal)?;
    let mut kept = Vec::new();
    let (mut later_rounds_kept, mut later_rounds_rerun) = (0, 0);
    for (k, step) in steps.into_iter().enumerate() {
        control.check().map_err(|_| ImproveError::Cancelled)?;
        control.report("improve", k as f64 / step_count);
        if step != bridge::ImproveStep::Shrink {
            editor.run(step, &interrupt).map_err(internal)?;
            continue;
        }
        let count = editor.vertex_count().map_err(internal)?;
        let rule = shrink::KeepRule {
            target: params
                .max_vertices
                .unwrap_or(count)
                .max(editor_params.min_vertices),
            min_vertices: editor_params.min_vertices,
            quality_angle_deg: shrink.quality_angle_deg,
            clean_volume_cost: shrink.clean_volume_cost,
        };
        let face_clearance = shrink.face_clearance * editor_params.tighten_gap_length;
        let shrunk = shrink::shrink(
            &mut editor,
            &moves(params),
            shrink,
            &rule,
            face_clearance,
            &interrupt,
        )
        .map_err(|e| match e {
            ImproveError::Internal(e) => internal(e),
            e => e,
        })?;
        later_rounds_kept += shrunk.later_rounds_kept;
        later_rounds_rerun += shrunk.later_rounds_rerun;
        kept.push(shrunk.choice);
    }
    let counts = editor.counts().map_err(internal)?;
    Ok(Improved {
        mesh: editor.mesh().map_err(internal)?,
        report: ImproveReport {
            before,
            after: editor.quality().map_err(internal)?,
            splits: counts.splits,
            collapses: counts.collapses,
            flips: counts.flips,
            moves: counts.moves,
            refused_splits: counts.refused_splits,
            refused_collapses: counts.refused_collapses,
            refused_flips: counts.refused_flips,
            refused_moves: counts.refused_moves,
            later_rounds_kept,
            later_rounds_rerun,
            shrink: flows,
            kept,
        },
    })
}

/// What the editor is told: the thresholds of `params` (lengths in model units, fractions of
/// `diagonal`), the flow's settings of `shrink`, and `threads` (2 only where the flow runs:
/// nothing else uses the helper thread).
fn editor_params(
    params: &ImproveParams,
    shrink: &ShrinkParams,
    diagonal: f64,
    threads: u32,
) -> bridge::EditorParams {
    bridge::EditorParams {
        cap_angle_deg: params.cap_angle_deg,
        needle_ratio: params.needle_ratio,
        max_valence: params.max_valence,
        flip_angle_deg: params.flip_angle_deg,
        passes: params.passes,
        needle_passes: match params.needle_sweeps {
            NeedleSweeps::Passes => params.passes,
            NeedleSweeps::UntilNoneCollapses => u32::MAX,
        },
        cap_removal: match params.cap_removal {
            CapRemoval::Ours => bridge::CapRemoval::Ours,
            CapRemoval::PaperSplit => bridge::CapRemoval::PaperSplit,
            CapRemoval::PaperSplitNeedles => bridge::CapRemoval::PaperSplitNeedles,
        },
        needle_test: match params.needle_test {
            NeedleTest::Guard => bridge::NeedleTest::Guard,
            NeedleTest::PaperOutside => bridge::NeedleTest::PaperOutside,
            NeedleTest::PaperNoFold => bridge::NeedleTest::PaperNoFold,
            NeedleTest::PaperPurpose => bridge::NeedleTest::PaperPurpose,
        },
        foot_margin: FOOT_MARGIN,
        short_edge_length: params.short_edge_of_diagonal * diagonal,
        max_vertices: params.max_vertices.unwrap_or(0),
        min_vertices: params.min_vertices.unwrap_or(0),
        tighten_gap_length: params.tighten_gap_of_diagonal * diagonal,
        far_gaps: FAR_GAPS,
        move_keeps: MOVE_KEEPS.to_vec(),
        shrink_sweeps: shrink.sweeps,
        shrink_min_gain: shrink.min_gain,
        shrink_slide_min_rate: shrink.slide_min_rate,
        flow_first_step: shrink.first_step,
        flow_longer_steps: shrink.longer_steps.clone(),
        relax_tries: shrink
            .relax_tries
            .iter()
            .map(|&(step, lift)| bridge::RelaxTry { step, lift })
            .collect(),
        collapse_lifts: shrink.collapse_lifts.clone(),
        collapse_passes: shrink
            .collapse_passes
            .iter()
            .map(|p| bridge::CollapsePass {
                angle_rule: p.angle_rule,
                placements: p.placements,
            })
            .collect(),
        quality_angle_deg: shrink.quality_angle_deg,
        threads,
    }
}

impl std::ops::AddAssign<&Quality> for Quality {
    /// Adds the quality of another cluster's cage: the counts summed, the worst valence and
    /// angle of both.
    fn add_assign(&mut self, other: &Quality) {
        self.vertices += other.vertices;
        self.caps += other.caps;
        self.needles += other.needles;
        self.high_valence += other.high_valence;
        self.max_valence = self.max_valence.max(other.max_valence);
        self.min_angle_deg = self.min_angle_deg.min(other.min_angle_deg);
    }
}

impl std::ops::AddAssign<&ImproveReport> for ImproveReport {
    /// Adds the report of another cluster's improvement: the qualities and counts summed, a
    /// shrink when either shrank, the choices of both in order.
    fn add_assign(&mut self, other: &ImproveReport) {
        self.before += &other.before;
        self.after += &other.after;
        self.splits += other.splits;
        self.collapses += other.collapses;
        self.flips += other.flips;
        self.moves += other.moves;
        self.refused_splits += other.refused_splits;
        self.refused_collapses += other.refused_collapses;
        self.refused_flips += other.refused_flips;
        self.refused_moves += other.refused_moves;
        self.later_rounds_kept += other.later_rounds_kept;
        self.later_rounds_rerun += other.later_rounds_rerun;
        self.shrink |= other.shrink;
        self.kept.extend_from_slice(&other.kept);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stages::verify::verify;
    use crate::testshapes::{boxes, cuboid};
    use glam::DVec3;

    /// Our defaults without the shrink flow, which would otherwise follow, and change, what
    /// each of these tests looks at.
    fn without_shrink() -> ImproveParams {
        ImproveParams {
            tightening: Tightening::Moves { rebalance: true },
            ..ImproveParams::default()
        }
    }

    /// The cube [-1, 1]^3 with its top face (z = 1) replaced: `top` adds vertices (indices 8
    /// on) and `top_triangles` covers the top, using corners 4 (-1,-1), 5 (1,-1), 6 (-1,1) and
    /// 7 (1,1). Every cube corner is a corner of solid 0; the added vertices are of none.
    fn cube_with_top(top: &[[f64; 3]], top_triangles: &[[u32; 3]]) -> (Mesh, Vec<Option<usize>>) {
        let cube = cuboid([-1.0; 3], [1.0; 3]);
        let mut positions = cube.positions().to_vec();
        positions.extend_from_slice(top);
        let is_top = |t: &[u32; 3]| t.iter().all(|&i| cube.positions()[i as usize][2] == 1.0);
        let mut triangles: Vec<[u32; 3]> = cube
            .triangles()
            .iter()
            .filter(|t| !is_top(t))
            .copied()
            .collect();
        triangles.extend_from_slice(top_triangles);
        let corner_of = (0..positions.len()).map(|i| (i < 8).then_some(0)).collect();
        (Mesh::new(positions, triangles).unwrap(), corner_of)
    }

    #[test]
    fn the_schedule_runs_only_the_papers_steps_when_ours_are_off() {
        use bridge::ImproveStep as S;
        let paper_only = ImproveParams {
            short_edge_of_diagonal: 0.0,
            tightening: Tightening::Off,
            ..without_shrink()
        };
        assert_eq!(
            schedule(&paper_only),
            [
                S::RemoveCaps,
                S::CollapseNeedles,
                S::FlipHighValence,
                S::RemoveCaps
            ]
        );
        assert_eq!(
            schedule(&without_shrink()),
            [
                S::RemoveCaps,
                S::CollapseNeedles,
                S::CollapseShortEdges,
                S::Tighten,
                S::Rebalance,
                S::FlipHighValence,
                S::RemoveCaps
            ]
        );
        assert_eq!(
            schedule(&ImproveParams::default()),
            [
                S::RemoveCaps,
                S::CollapseNeedles,
                S::CollapseShortEdges,
                S::Shrink,
                S::FlipHighValence,
                S::RemoveCaps
            ]
        );
        let sized = ImproveParams {
            max_vertices: Some(40),
            min_vertices: Some(40),
            tightening: Tightening::Moves { rebalance: false },
            ..without_shrink()
        };
        let steps = schedule(&sized);
        assert_eq!(
            steps.iter().filter(|&&s| s == S::CollapseToBudget).count(),
            2
        );
        assert_eq!(steps.last(), Some(&S::CollapseToBudget), "{steps:?}");
        assert!(steps.contains(&S::Refine) && !steps.contains(&S::Rebalance));
    }

    #[test]
    fn turning_the_flow_off_keeps_its_baselines_moves() {
        let flow = Tightening::Shrink(ShrinkParams::default());
        let moves = Tightening::Moves { rebalance: true };
        assert_eq!(flow.clone().without_shrink(), moves);
        assert_eq!(
            flow.clone().without_rebalance().without_shrink(),
            Tightening::Moves { rebalance: false }
        );
        assert_eq!(moves.clone().without_shrink(), moves);
        assert_eq!(Tightening::Off.without_rebalance(), Tightening::Off);
        let no_rebalance = ImproveParams {
            tightening: flow.without_rebalance(),
            ..ImproveParams::default()
        };
        // The flow's baseline is the moves without the rebalancing.
        assert_eq!(super::moves(&no_rebalance), [bridge::ImproveStep::Tighten]);
    }

    #[test]
    fn the_shrink_flow_says_which_cage_it_kept() {
        // A 2-cube around a 1-cube: the flow and its baseline both pull the corners in.
        let cage = cuboid([-1.0; 3], [1.0; 3]);
        let model = cuboid([-0.5; 3], [0.5; 3]);
        let out = improve(&cage, &[Some(0); 8], &model, &ImproveParams::default(), 1.0).unwrap();
        assert!(out.report.shrink);
        assert_eq!(out.report.kept.len(), 1, "{:?}", out.report);
        let report = serde_json::to_value(&out.report).unwrap();
        let why = &report["kept"][0]["why"];
        assert!(
            ["not_finite", "count", "angle_rule", "volume"].contains(&why.as_str().unwrap()),
            "{report}"
        );
        let moves = ImproveParams {
            tightening: Tightening::Moves { rebalance: true },
            ..ImproveParams::default()
        };
        let out = improve(&cage, &[Some(0); 8], &model, &moves, 1.0).unwrap();
        assert!(!out.report.shrink && out.report.kept.is_empty());
    }

    #[test]
    fn the_papers_schedule_has_no_final_cap_sweep() {
        use bridge::ImproveStep as S;
        assert_eq!(
            schedule(&ImproveParams::paper()),
            [S::RemoveCaps, S::CollapseNeedles, S::FlipHighValence]
        );
        let paper = ImproveParams::paper();
        assert_eq!(paper.cap_removal, CapRemoval::PaperSplitNeedles);
        assert_eq!(paper.needle_test, NeedleTest::PaperPurpose);
        assert_eq!(paper.needle_sweeps, NeedleSweeps::UntilNoneCollapses);
        assert_eq!(paper.passes, 1);
        let ours = ImproveParams::default();
        assert_eq!(
            (
                ours.cap_removal,
                ours.needle_test,
                ours.needle_sweeps,
                ours.final_cap_sweep
            ),
            (
                CapRemoval::Ours,
                NeedleTest::Guard,
                NeedleSweeps::Passes,
                true
            )
        );
        assert_eq!(
            serde_json::to_value(CapRemoval::PaperSplit).unwrap(),
            "paper_split"
        );
        assert_eq!(
            serde_json::to_value(NeedleTest::PaperOutside).unwrap(),
            "paper_outside"
        );
    }

    /// The cap fixture of `a_cap_is_removed`: C just off the top diagonal 4-7, so (7, 4, C) has
    /// a 174 degree angle at C over the edge 4-7, whose midpoint is (0, 0, 1).
    fn cube_with_a_cap() -> (Mesh, Vec<Option<usize>>) {
        cube_with_top(
            &[[0.05, -0.05, 1.0]],
            &[[4, 5, 8], [5, 7, 8], [7, 4, 8], [4, 7, 6]],
        )
    }

    #[test]
    fn the_papers_cap_step_splits_at_the_midpoint_and_keeps_the_shape() {
        let (cage, corner_of) = cube_with_a_cap();
        let model = cuboid([-0.5; 3], [0.5; 3]);
        // No needle counts (the ratio is tiny) and the halves are not taken as needles, so the
        // split is all that happens.
        let params = ImproveParams {
            needle_ratio: 1e-9,
            cap_removal: CapRemoval::PaperSplit,
            ..ImproveParams::paper()
        };
        let out = improved_with(&cage, &corner_of, &model, &params);
        assert_eq!(out.report.before.caps, 1);
        assert_eq!(
            (out.report.splits, out.report.flips, out.report.collapses),
            (1, 0, 0),
            "{:?}",
            out.report
        );
        assert_eq!(out.mesh.positions().len(), 10);
        let o = out
            .mesh
            .positions()
            .iter()
            .position(|&p| p == [0.0, 0.0, 1.0])
            .expect("the midpoint of 4-7 is a vertex");
        // O is linked to both C (8) and the far vertex D (6).
        let c = out
            .mesh
            .positions()
            .iter()
            .position(|&p| p == [0.05, -0.05, 1.0])
            .unwrap();
        let d = out
            .mesh
            .positions()
            .iter()
            .position(|&p| p == [-1.0, 1.0, 1.0])
            .unwrap();
        let linked = |a: usize, b: usize| {
            out.mesh
                .triangles()
                .iter()
                .any(|t| t.contains(&(a as u32)) && t.contains(&(b as u32)))
        };
        assert!(linked(o, c) && linked(o, d));
        assert!(
            (out.mesh.signed_volume() - 8.0).abs() < 1e-12,
            "volume {}",
            out.mesh.signed_volume()
        );
        // Ours flips the diagonal instead and adds no vertex.
        let ours = ImproveParams {
            needle_ratio: 1e-9,
            ..paper_only()
        };
        let out = improved_with(&cage, &corner_of, &model, &ours);
        assert_eq!(out.mesh.positions().len(), 9, "{:?}", out.report);
        assert_eq!(out.report.after.caps, 0);
    }

    #[test]
    fn the_papers_cap_step_then_its_needle_step_remove_the_cap() {
        let (cage, corner_of) = cube_with_a_cap();
        let out = improved_with(
            &cage,
            &corner_of,
            &cuboid([-0.5; 3], [0.5; 3]),
            &ImproveParams::paper(),
        );
        assert_eq!(out.report.splits, 1, "{:?}", out.report);
        assert!(out.report.collapses >= 1, "{:?}", out.report);
        assert_eq!(out.report.after.caps, 0, "{:?}", out.report);
        // Every move was within the flat top: the shape is the cube's.
        assert!((out.mesh.signed_volume() - 8.0).abs() < 1e-12);
    }

    /// The cube with a vertex C over corner 5 at height `z`, joined to the four top corners: a
    /// tent (z > 1) or a dent (z < 1); (4, 5, C) and (5, 7, C) are needles.
    fn cube_with_apex_at(z: f64) -> (Mesh, Vec<Option<usize>>) {
        cube_with_top(
            &[[0.95, -0.95, z]],
            &[[4, 5, 8], [5, 7, 8], [7, 6, 8], [6, 4, 8]],
        )
    }

    #[test]
    fn the_papers_needle_test_refuses_a_collapse_into_the_cage() {
        // A tent: C into corner 5 would flatten it (the new faces inside the old cage), and 5
        // into C would move the corner's side faces out past C's inside. The guard alone, with
        // nothing of the model in the tent, accepts the first.
        let (cage, corner_of) = cube_with_apex_at(1.1);
        let model = cuboid([-0.5; 3], [0.5; 3]);
        let outside = ImproveParams {
            needle_test: NeedleTest::PaperOutside,
            ..ImproveParams::paper()
        };
        let paper = improved_with(&cage, &corner_of, &model, &outside);
        assert!(paper.report.before.needles >= 1);
        assert_eq!(paper.report.collapses, 0, "{:?}", paper.report);
        assert!(paper.report.refused_collapses >= 1, "{:?}", paper.report);
        assert_eq!(paper.mesh.positions().len(), 9);
        // Ours, the no-fold reading (flattening the tent turns no face over) and the guard alone
        // (the profile's reading) take it.
        for needle_test in [
            NeedleTest::Guard,
            NeedleTest::PaperNoFold,
            NeedleTest::PaperPurpose,
        ] {
            let params = ImproveParams {
                needle_test,
                ..ImproveParams::paper()
            };
            let out = improved_with(&cage, &corner_of, &model, &params);
            assert_eq!(
                out.mesh.positions().len(),
                8,
                "{needle_test:?}: {:?}",
                out.report
            );
        }
        // With a part of the model in the tent, the guard refuses it in every reading.
        let tall = boxes(&[
            ([-0.5; 3], [0.5; 3]),
            ([0.9, -0.97, 1.01], [0.94, -0.93, 1.04]),
        ]);
        let out = improved_with(&cage, &corner_of, &tall, &ImproveParams::paper());
        assert_eq!(out.mesh.positions().len(), 9, "{:?}", out.report);
    }

    /// The cube with C on its top near the diagonal 4-7 but off its middle (at 0.57 of the
    /// half-diagonal toward 7, 0.07 beside it): (7, 4, C) is a cap of 173 degrees over 4-7. Split
    /// at the midpoint O = (0, 0, 1), both halves are caps again ((C, 7, O) at C, (4, O, C) at
    /// O), and neither is a needle by the edge ratio (0.40 and 0.29).
    fn cube_with_an_off_centre_cap() -> (Mesh, Vec<Option<usize>>) {
        cube_with_top(
            &[[0.45, 0.35, 1.0]],
            &[[4, 5, 8], [5, 7, 8], [7, 4, 8], [4, 7, 6]],
        )
    }

    #[test]
    fn the_papers_split_halves_are_taken_as_needles() {
        let (cage, corner_of) = cube_with_an_off_centre_cap();
        let model = cuboid([-0.5; 3], [0.5; 3]);
        let split = ImproveParams {
            cap_removal: CapRemoval::PaperSplit,
            ..ImproveParams::paper()
        };
        let left = improved_with(&cage, &corner_of, &model, &split);
        assert_eq!(left.report.before.caps, 1);
        assert_eq!(left.report.splits, 1, "{:?}", left.report);
        assert_eq!(left.report.after.caps, 2, "{:?}", left.report);
        assert_eq!(left.report.collapses, 0, "{:?}", left.report);
        // Taken as needles, the halves lose their edge CO, and with it the cap; the top stays
        // flat.
        let taken = improved_with(&cage, &corner_of, &model, &ImproveParams::paper());
        assert_eq!(taken.report.splits, 1, "{:?}", taken.report);
        assert!(taken.report.collapses >= 1, "{:?}", taken.report);
        assert_eq!(taken.report.after.caps, 0, "{:?}", taken.report);
        assert!((taken.mesh.signed_volume() - 8.0).abs() < 1e-12);
    }

    #[test]
    fn the_papers_needle_test_accepts_a_collapse_that_adds_volume() {
        // A dent: C into corner 5 fills it, every new face on or outside the old cage.
        let (cage, corner_of) = cube_with_apex_at(0.9);
        let outside = ImproveParams {
            needle_test: NeedleTest::PaperOutside,
            ..ImproveParams::paper()
        };
        let out = improved_with(&cage, &corner_of, &cuboid([-0.5; 3], [0.5; 3]), &outside);
        assert!(out.report.collapses >= 1, "{:?}", out.report);
        assert_eq!(out.mesh.positions().len(), 8, "{:?}", out.report);
        assert!(
            out.mesh.signed_volume() > cage.signed_volume(),
            "{} vs {}",
            out.mesh.signed_volume(),
            cage.signed_volume()
        );
    }

    fn valence_at(mesh: &Mesh, p: [f64; 3]) -> usize {
        let v = mesh
            .positions()
            .iter()
            .position(|&q| q == p)
            .expect("the vertex is there") as u32;
        mesh.triangles().iter().filter(|t| t.contains(&v)).count()
    }

    /// The paper's three operations only (no short-edge collapses, no tightening).
    fn paper_only() -> ImproveParams {
        ImproveParams {
            short_edge_of_diagonal: 0.0,
            tightening: Tightening::Off,
            ..Default::default()
        }
    }

    fn improved(cage: &Mesh, corner_of: &[Option<usize>], model: &Mesh) -> Improved {
        improved_with(cage, corner_of, model, &paper_only())
    }

    fn improved_with(
        cage: &Mesh,
        corner_of: &[Option<usize>],
        model: &Mesh,
        params: &ImproveParams,
    ) -> Improved {
        let before = verify(cage, model).unwrap();
        assert!(before.passed(), "bad fixture: {:?}", before.failures());
        let out = improve(cage, corner_of, model, params, 1.0).unwrap();
        let after = verify(&out.mesh, model).unwrap();
        assert!(
            after.passed(),
            "improvement broke the cage: {:?}",
            after.failures()
        );
        out
    }

    /// A double cone over a 20-point star (radii alternating 1 and 0.6) at z = 0, apexes at
    /// z = 3 and z = -1: both apexes have valence 20 and 11 degree angles, and the edges to
    /// the inner star points are concave. Every vertex counts as a corner of one solid, so no
    /// needle is collapsed. `extra` adds separate closed components to the cage.
    fn star_bipyramid(extra: &[Mesh]) -> (Mesh, Vec<Option<usize>>) {
        let n = 20u32;
        let mut positions = vec![[0.0, 0.0, 3.0], [0.0, 0.0, -1.0]];
        for k in 0..n {
            let angle = std::f64::consts::TAU * k as f64 / n as f64;
            let r = if k % 2 == 0 { 1.0 } else { 0.6 };
            positions.push([r * angle.cos(), r * angle.sin(), 0.0]);
        }
        let ring = |k: u32| 2 + k % n;
        let mut triangles: Vec<[u32; 3]> = (0..n)
            .flat_map(|k| [[0, ring(k), ring(k + 1)], [1, ring(k + 1), ring(k)]])
            .collect();
        for part in extra {
            let base = positions.len() as u32;
            positions.extend_from_slice(part.positions());
            triangles.extend(part.triangles().iter().map(|t| t.map(|i| i + base)));
        }
        let corner_of = vec![Some(0); positions.len()];
        (Mesh::new(positions, triangles).unwrap(), corner_of)
    }

    /// The cube with its top divided around a 3 x 3 grid of inner points (spacing 0.5, the
    /// middle one raised by `lift`), joined to the four corners by a band of triangles: no cap,
    /// no needle, valence at most 8, so only short-edge collapses change it.
    fn cube_with_grid_top(lift: f64) -> (Mesh, Vec<Option<usize>>) {
        let mut top = Vec::new();
        for j in 0..3 {
            for i in 0..3 {
                let z = if (i, j) == (1, 1) { 1.0 + lift } else { 1.0 };
                top.push([-0.5 + 0.5 * i as f64, -0.5 + 0.5 * j as f64, z]);
            }
        }
        let p = |i: u32, j: u32| 8 + 3 * j + i;
        let mut triangles = Vec::new();
        for j in 0..2 {
            for i in 0..2 {
                let (a, b, c, d) = (p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
                triangles.extend([[a, b, c], [a, c, d]]);
            }
        }
        // Counter-clockwise seen from above: the corners, and the inner points along each side.
        let corners = [4, 5, 7, 6];
        let sides = [
            [p(0, 0), p(1, 0), p(2, 0)],
            [p(2, 0), p(2, 1), p(2, 2)],
            [p(2, 2), p(1, 2), p(0, 2)],
            [p(0, 2), p(0, 1), p(0, 0)],
        ];
        for (s, [first, mid, last]) in sides.into_iter().enumerate() {
            let (a, b) = (corners[s], corners[(s + 1) % 4]);
            triangles.extend([[a, b, mid], [a, mid, first], [b, last, mid]]);
        }
        cube_with_top(&top, &triangles)
    }

    #[test]
    fn short_edges_are_collapsed_only_when_asked() {
        let (cage, corner_of) = cube_with_grid_top(0.0);
        let model = cuboid([-0.5; 3], [0.5; 3]);
        let paper = improved(&cage, &corner_of, &model);
        assert_eq!(paper.mesh.positions().len(), 8 + 9, "{:?}", paper.report);
        let params = ImproveParams {
            short_edge_of_diagonal: 0.6,
            tightening: Tightening::Off,
            ..Default::default()
        };
        let out = improved_with(&cage, &corner_of, &model, &params);
        assert!(
            out.mesh.positions().len() <= 8 + 4,
            "{} vertices: {:?}",
            out.mesh.positions().len(),
            out.report
        );
        assert_eq!(out.report.after.caps, 0);
    }

    #[test]
    fn a_vertex_budget_is_met_by_guarded_collapses() {
        // The grid top has 9 extra vertices and no short edge below 0.01: only the budget
        // removes them, and it stops at the budget.
        let (cage, corner_of) = cube_with_grid_top(0.0);
        let model = cuboid([-0.5; 3], [0.5; 3]);
        let params = ImproveParams {
            short_edge_of_diagonal: 0.01,
            max_vertices: Some(12),
            tightening: Tightening::Off,
            ..Default::default()
        };
        let out = improved_with(&cage, &corner_of, &model, &params);
        assert_eq!(out.mesh.positions().len(), 12, "{:?}", out.report);
        assert_eq!(out.report.after.caps, 0);
    }

    #[test]
    fn a_vertex_budget_stops_where_the_guard_refuses() {
        // The peak over the model's spike cannot go (see the test below) and the eight cube
        // corners belong to one solid: a budget of 4 cannot be met, and the cage stays good.
        let (cage, corner_of) = cube_with_grid_top(0.3);
        let model = boxes(&[
            ([-0.5; 3], [0.5; 3]),
            ([-0.02, -0.02, 0.4], [0.02, 0.02, 1.2]),
        ]);
        let params = ImproveParams {
            short_edge_of_diagonal: 0.0,
            max_vertices: Some(4),
            tightening: Tightening::Off,
            ..Default::default()
        };
        let out = improved_with(&cage, &corner_of, &model, &params);
        assert!(out.mesh.positions().len() > 4, "{:?}", out.report);
        assert!(out.report.refused_collapses > 0, "{:?}", out.report);
        assert!(out.mesh.positions().contains(&[0.0, 0.0, 1.3]));
    }

    #[test]
    fn a_minimum_count_refines_a_loose_cage_where_it_is_loosest() {
        // A 2-cube around a 1-cube: the tightening alone pulls the corners in part of the way;
        // splits at the corners let them and the new vertices go further.
        let cage = cuboid([-1.0; 3], [1.0; 3]);
        let model = cuboid([-0.5; 3], [0.5; 3]);
        let corner_of = vec![None; 8];
        let far = |out: &Improved| {
            out.mesh
                .positions()
                .iter()
                .map(|p| {
                    let d = DVec3::from(*p).abs() - DVec3::splat(0.5);
                    d.max(DVec3::ZERO).length()
                })
                .fold(0.0, f64::max)
        };
        let tightened = improved_with(&cage, &corner_of, &model, &without_shrink());
        let params = ImproveParams {
            min_vertices: Some(14),
            ..without_shrink()
        };
        let refined = improved_with(&cage, &corner_of, &model, &params);
        assert_eq!(refined.mesh.positions().len(), 14, "{:?}", refined.report);
        assert!(refined.report.splits >= 6, "{:?}", refined.report);
        assert!(
            far(&refined) < far(&tightened),
            "{} vs {}",
            far(&refined),
            far(&tightened)
        );
    }

    #[test]
    fn a_minimum_count_without_tightening_is_refused() {
        let params = ImproveParams {
            min_vertices: Some(10),
            tightening: Tightening::Off,
            ..Default::default()
        };
        assert!(matches!(params.validate(), Err(ImproveError::Conflict(_))));
    }

    #[test]
    fn a_vertex_budget_below_four_is_rejected() {
        let params = ImproveParams {
            max_vertices: Some(3),
            ..Default::default()
        };
        assert!(matches!(
            params.validate(),
            Err(ImproveError::BadParam {
                name: "vertex budget",
                ..
            })
        ));
    }

    #[test]
    fn a_short_edge_collapse_into_the_model_is_refused() {
        // The middle point is raised into a peak over a thin spike of the model: merging it
        // into any neighbour would bring the top down through the spike.
        let (cage, corner_of) = cube_with_grid_top(0.3);
        let model = boxes(&[
            ([-0.5; 3], [0.5; 3]),
            ([-0.02, -0.02, 0.4], [0.02, 0.02, 1.2]),
        ]);
        let params = ImproveParams {
            short_edge_of_diagonal: 0.6,
            tightening: Tightening::Off,
            ..Default::default()
        };
        let out = improved_with(&cage, &corner_of, &model, &params);
        assert!(out.report.refused_collapses > 0, "{:?}", out.report);
        assert!(
            out.mesh.positions().contains(&[0.0, 0.0, 1.3]),
            "the peak moved: {:?}",
            out.report
        );
    }

    #[test]
    fn tightening_pulls_the_corners_in_but_keeps_the_gap() {
        // A 2-cube around a 1-cube: each cage corner is 0.87 from the model's nearest corner.
        let cage = cuboid([-1.0; 3], [1.0; 3]);
        let model = cuboid([-0.5; 3], [0.5; 3]);
        let params = ImproveParams {
            tightening: Tightening::Moves { rebalance: true },
            tighten_gap_of_diagonal: 0.2,
            ..paper_only()
        };
        let out = improved_with(&cage, &[Some(0); 8], &model, &params);
        let volume = out.mesh.signed_volume();
        assert!(volume < 0.9 * 8.0, "volume {volume}: nothing moved");
        let check = verify(&out.mesh, &model).unwrap();
        let nearest = check
            .vertex_distances
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        assert!(nearest >= 0.2 - 1e-12, "a vertex came {nearest} near");
        assert!(out.report.moves > 0, "{:?}", out.report);
        // Off, nothing moves.
        let still = improved_with(&cage, &[Some(0); 8], &model, &paper_only());
        assert_eq!(still.mesh.signed_volume(), 8.0);
        assert_eq!(still.report.moves, 0);
    }

    #[test]
    fn a_collapse_that_would_leave_a_model_part_outside_is_refused() {
        // A tent over corner 5, its apex C 0.38 from the corner; a small separate part of the
        // model floats in the tent, above the cube's top. Merging C into corner 5 would flatten
        // the tent without touching that part, leaving it outside: the probe check refuses it.
        let (cage, corner_of) = cube_with_top(
            &[[0.8, -0.8, 1.25]],
            &[[4, 5, 8], [5, 7, 8], [7, 6, 8], [6, 4, 8]],
        );
        let model = boxes(&[
            ([-0.5; 3], [0.5; 3]),
            ([0.76, -0.84, 1.05], [0.84, -0.76, 1.1]),
        ]);
        let params = ImproveParams {
            short_edge_of_diagonal: 0.5,
            tightening: Tightening::Off,
            ..Default::default()
        };
        // `improved_with` asserts that the result still passes verification, the floating
        // part inside included.
        let out = improved_with(&cage, &corner_of, &model, &params);
        assert!(out.report.refused_collapses > 0, "{:?}", out.report);
    }

    #[test]
    fn a_high_valence_fan_is_flipped() {
        let (cage, corner_of) = star_bipyramid(&[]);
        let out = improved(&cage, &corner_of, &cuboid([-0.2; 3], [0.2; 3]));
        assert_eq!(out.report.before.max_valence, 20);
        // The ten concave edges at the top apex go (20 -> 10); the bottom apex's twins then
        // cannot, as each flip there would make an edge that already exists.
        assert_eq!(out.report.flips, 10, "{:?}", out.report);
        assert_eq!(valence_at(&out.mesh, [0.0, 0.0, 3.0]), 10);
        assert!(out.report.after.min_angle_deg > out.report.before.min_angle_deg);
    }

    #[test]
    fn a_flip_that_would_cut_the_cage_itself_is_refused() {
        // A small separate box stands in the notch at inner star point 1 (18 degrees), through
        // the face that flipping the top edge there would make.
        let (c, s) = (
            0.9 * 18f64.to_radians().cos(),
            0.9 * 18f64.to_radians().sin(),
        );
        let obstacle = cuboid([c - 0.03, s - 0.03, 0.05], [c + 0.03, s + 0.03, 0.3]);
        let (cage, corner_of) = star_bipyramid(&[obstacle]);
        let out = improved(&cage, &corner_of, &cuboid([-0.2; 3], [0.2; 3]));
        assert!(out.report.refused_flips >= 1, "{:?}", out.report);
        // The top apex keeps the blocked edge (valence 11, not 10); the bottom apex may then
        // flip its own edge to that star point instead.
        assert_eq!(
            valence_at(&out.mesh, [0.0, 0.0, 3.0]),
            11,
            "{:?}",
            out.report
        );
    }

    #[test]
    fn a_cap_flip_that_would_cut_into_the_model_is_refused() {
        // The cap fixture again, but C is sunk a little (z = 0.95), so the diagonal 4-7 is a
        // ridge; a thin pillar of the model rises just under the flat half of the top, where
        // the flipped edge C-6 would pass 4 hundredths lower.
        let (cage, corner_of) = cube_with_top(
            &[[0.05, -0.05, 0.95]],
            &[[4, 5, 8], [5, 7, 8], [7, 4, 8], [4, 7, 6]],
        );
        let model = boxes(&[
            ([-0.5; 3], [0.5; 3]),
            ([-0.07, 0.03, 0.9], [-0.03, 0.07, 0.99]),
        ]);
        let out = improved(&cage, &corner_of, &model);
        assert!(out.report.refused_flips >= 1, "{:?}", out.report);
        assert_eq!(
            out.report.after.caps, 0,
            "the cap went another way: {:?}",
            out.report
        );
    }

    #[test]
    fn a_cap_is_removed() {
        // C sits just off the top diagonal 4-7: the triangle (7, 4, C) has a 174 degree angle.
        let (cage, corner_of) = cube_with_top(
            &[[0.05, -0.05, 1.0]],
            &[[4, 5, 8], [5, 7, 8], [7, 4, 8], [4, 7, 6]],
        );
        let out = improved(&cage, &corner_of, &cuboid([-0.5; 3], [0.5; 3]));
        assert_eq!(out.report.before.caps, 1);
        assert_eq!(out.report.after.caps, 0, "{:?}", out.report);
        assert!(out.report.after.min_angle_deg > out.report.before.min_angle_deg);
    }

    #[test]
    fn a_needle_is_collapsed() {
        // C next to corner 5: the triangle (4, 5, C) has edges 2, 0.07 and 1.95.
        let (cage, corner_of) = cube_with_top(
            &[[0.95, -0.95, 1.0]],
            &[[4, 5, 8], [5, 7, 8], [7, 6, 8], [6, 4, 8]],
        );
        let out = improved(&cage, &corner_of, &cuboid([-0.5; 3], [0.5; 3]));
        assert!(out.report.before.needles >= 1);
        assert_eq!(out.report.after.needles, 0, "{:?}", out.report);
        assert_eq!(
            out.mesh.positions().len(),
            8,
            "C was merged into the corner"
        );
        assert!(out.report.collapses >= 1);
    }

    #[test]
    fn two_corners_of_one_box_are_never_merged() {
        // A thin slab: every side triangle is a needle, but each short edge joins two corners
        // of the same box, so nothing is collapsed.
        let slab = cuboid([-1.0, -1.0, -0.05], [1.0, 1.0, 0.05]);
        let corner_of = vec![Some(0); 8];
        let out = improved(
            &slab,
            &corner_of,
            &cuboid([-0.5, -0.5, -0.01], [0.5, 0.5, 0.01]),
        );
        assert!(out.report.before.needles > 0);
        assert_eq!(out.report.collapses, 0);
        assert_eq!(out.mesh.positions().len(), 8);
    }

    #[test]
    fn a_collapse_that_would_cut_into_the_model_is_refused() {
        // A low tent over corner 5 makes needles; the model rises into the tent, and a small
        // part of it sits in the cube's corner below, so neither collapse direction of the
        // short edge is safe.
        let (cage, corner_of) = cube_with_top(
            &[[0.99, -0.99, 1.15]],
            &[[4, 5, 8], [5, 7, 8], [7, 6, 8], [6, 4, 8]],
        );
        let model = boxes(&[
            ([0.5, -0.95, 0.5], [0.95, -0.5, 1.03]),
            ([0.99, -0.998, 0.98], [0.998, -0.99, 0.99]),
        ]);
        let out = improved(&cage, &corner_of, &model);
        assert!(out.report.refused_collapses >= 1, "{:?}", out.report);
        assert_eq!(out.mesh.positions().len(), 9, "the tent's apex stays");
    }
}
