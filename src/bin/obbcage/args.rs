//! The command line: every flag, with its default from the library's parameter structs, and
//! the mapping of the flags onto [`CageParams`] (one flag, one field).

use crate::Failure;
use clap::parser::ValueSource;
use clap::{ArgMatches, Args, Parser, Subcommand, ValueEnum};
use obbcage::preview::{PreviewParams, View};
use obbcage::stages::handles::HandleParams;
use obbcage::stages::improve::{CapRemoval, NeedleSweeps, NeedleTest};
use obbcage::stages::merge::MergeTest;
use obbcage::stages::metrics::gaps::GapParams;
use obbcage::stages::tree::{JumpReading, SectionReading, Smoothing, T1Reading};
use obbcage::stages::voxel::parts::{self, Parts};
use obbcage::stages::voxel::OverCap;
use obbcage::{
    CageParams, ImproveParams, MergeParams, Profile, RefineParams, RepairParams, ShrinkParams,
    SplitRule, Tightening, TreeParams, VerifyParams, VoxelParams, VoxelSize,
};
use std::path::PathBuf;

// The headings of `generate --help` (and `batch`'s, for the flags it passes on). `-h` shows the
// everyday flags of each; `--help` every flag.
const OUTPUT: &str = "Output";
const SIZE: &str = "Size and budget";
const QUALITY: &str = "Quality";
const PAPER: &str = "Paper";
const ADVANCED: &str = "Advanced";

#[derive(Parser)]
#[command(
    name = "obbcage",
    version,
    about = "Automatic cage generation by improved OBBs (Xian, Lin, Gao 2012)"
)]
#[command(
    long_about = "Turns a dense closed triangle mesh into a coarse closed cage for cage-based \
deformation (Mean Value / Green coordinates, Blender's Mesh Deform). Every cage written has been \
checked exactly: closed, oriented 2-manifold, no self-intersection, model strictly inside.\n\n\
The defaults are this project's best pipeline: the paper's stages with the paper's thresholds \
(each flag marked [paper]) and this project's additions (marked [ours]; the README says why each \
was chosen)."
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Subcommand)]
pub(crate) enum Command {
    /// Generate a verified cage for a mesh (OBJ, OFF, PLY or STL).
    ///
    /// Flags marked [paper] default to the paper's values (Xian, Lin, Gao 2012, section given);
    /// flags marked [ours] are this project's additions or choices.
    #[command(
        after_help = "Example:\n  obbcage generate models/homer.off -o homer.cage.obj --report homer.json --obbs homer.obbs.obj\n\n--help lists all flags, with what each does and why.",
        after_long_help = "Example:\n  obbcage generate models/homer.off -o homer.cage.obj --report homer.json --obbs homer.obbs.obj"
    )]
    Generate(GenerateArgs),
    /// Check any cage against its model: the exact verification and the figures that
    /// `generate` gives its own cages, for a hand-made cage, an alpha wrap or another tool's.
    ///
    /// Exit code 0 when the cage passes, 1 when it fails (the message and the report say which
    /// check failed, by how much and where), 2 for bad input.
    #[command(
        after_help = "Example:\n  obbcage check models/homer.off homer.cage.obj --report homer.check.json"
    )]
    Check(crate::check::CheckArgs),
    /// Generate cages for many models, each in its own process: a crash, a hang or an
    /// exhausted memory costs that model only, and each model's end is a line of
    /// DIR/results.jsonl at once (status ok, failed, bad-input, timeout or crashed).
    ///
    /// Takes generate's flags, passed on to every model. Exit code 0 when every input is ok,
    /// else 1; 2 for bad flags.
    #[command(
        after_help = "Examples:\n  obbcage batch models --out-dir cages --jobs 2\n  obbcage batch models --out-dir cages --resume\n  obbcage batch @list.txt --out-dir out/shard-$SLURM_ARRAY_TASK_ID --shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT\n  obbcage batch --summary out/shard-*\n\n--help lists all flags, with what each does and why.",
        after_long_help = "Examples:\n  obbcage batch models --out-dir cages --jobs 2\n  obbcage batch models --out-dir cages --resume\n  obbcage batch @list.txt --out-dir out/shard-$SLURM_ARRAY_TASK_ID --shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT\n  obbcage batch --summary out/shard-*"
    )]
    Batch(crate::batch::BatchArgs),
    /// Compare two batch runs model by model: status, verification, vertex count, volume
    /// ratio, smallest angle and time, as a table and a JSON summary.
    ///
    /// A and B are each a results.jsonl of `obbcage batch` or the folder holding it; a model is
    /// matched by its input path, and its last line counts. Exit code 1 when B lost a verified
    /// cage that A had (a model both ran), else 0; 2 for bad input (a file that cannot be read,
    /// a line that is not a record).
    #[command(
        after_help = "Examples:\n  obbcage compare cages-before cages-after\n  obbcage compare base/results.jsonl variant/results.jsonl --json compare.json"
    )]
    Compare(crate::compare::CompareArgs),
    /// Bind a model to its rest cage: compute the deformation weights once (paper section 4).
    #[command(
        after_help = "Example:\n  obbcage bind models/homer.off --cage homer.cage.obj -o homer.weights"
    )]
    Bind(crate::deform::BindArgs),
    /// Deform a model with its cage: the model follows the cage from its rest pose to each
    /// pose (paper section 4, Figs. 19-21).
    #[command(
        after_help = "Examples:\n  obbcage deform models/homer.off --cage homer.cage.obj --to homer.posed.obj -o homer.posed.model.obj\n  obbcage deform --weights homer.weights --to pose1.obj pose2.obj -o homer.off   (writes homer.1.off, homer.2.off)"
    )]
    Deform(crate::deform::DeformArgs),
}

/// Not a library enum: the library makes the two cages by two functions
/// ([`obbcage::generate_cage`] and `obbcage::voxel_cage::voxel_cage`).
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum MethodArg {
    /// The OBB method (Xian, Lin, Gao 2012), in the chosen profile
    Obb,
    /// The baseline of the paper's Fig. 13 (Ref. [12]): the outer surface of the voxels, at the
    /// voxel size of --resolution or --voxel-size; no tree, merge or improvement
    Voxel,
}

/// Not a mirror of [`Parts`]: its clusters carry the gap and the budget, which --parts-gap and
/// --parts-budget give; this is the choice alone.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum PartsArg {
    /// One grid per cluster of parts, each caged on its own, the cages joined
    Clusters,
    /// One grid over the whole model
    OneGrid,
}

/// The preview's parameters from the --preview-width, --preview-height and --preview-views
/// flags (of `generate` and of `deform`), the rest at their defaults.
pub(crate) fn preview_params(width: u32, height: u32, views: &[View]) -> PreviewParams {
    PreviewParams {
        width,
        height,
        views: views.to_vec(),
        ..Default::default()
    }
}

#[derive(Args)]
pub(crate) struct GenerateArgs {
    /// The model: a closed triangle or polygon mesh (.obj, .off, .ply, .stl, .glb, .gltf), or a point cloud
    /// (any of those with no faces, or .xyz / .pts text: x y z per line).
    pub(crate) model: PathBuf,

    /// Where to write the cage; the format follows the extension (.obj, .off, .ply, .stl, .glb, .gltf).
    /// Default: MODEL's file stem + ".cage.obj" in the current directory.
    #[arg(short, long, help_heading = OUTPUT)]
    pub(crate) output: Option<PathBuf>,

    /// Every flag that shapes the cage.
    #[command(flatten)]
    pub(crate) pipeline: PipelineArgs,

    /// Hierarchical cages (paper 3.5, Fig. 12): ETA,VARSIGMA levels separated by ':', one cage
    /// file per level, OUTPUT with ".levelK" before the extension.
    ///
    /// E.g. 0.75,0.3:0.8,0.6 (the paper's horse, 7 and 11 OBBs there). Larger eta and varsigma
    /// split more: finer cages with more OBBs. The model is voxelized once; each level gets its own
    /// tree, merge, union, improvement and verification, and its own file: OUTPUT with
    /// ".levelK" before the extension, K = 0, 1, ... in the order given (-o horse.obj writes
    /// horse.level0.obj, horse.level1.obj). --obbs and --keep-failed files get the same
    /// ".levelK"; --report and --json hold one entry per level. A level that fails
    /// verification gets no file (the verified levels are still written) and the exit code is 1.
    #[arg(long, help_heading = PAPER, hide_short_help = true, value_name = "ETA,VS:ETA,VS:...", conflicts_with_all = ["eta", "varsigma"])]
    pub(crate) levels: Option<String>,

    /// Local modification [paper 3.4/Fig. 18]: slice this leaf box further by the slicing
    /// rule, whatever the termination condition says (the guards against endless splitting may
    /// still refuse: the refine line and the report say so). ID is the `id` of an entry of
    /// `boxes` in the --obbs FILE.json of a run with the same flags. May be given several times.
    #[arg(long = "refine-obb", help_heading = PAPER, hide_short_help = true, value_name = "ID")]
    pub(crate) refine_obb: Vec<String>,

    /// Local modification [paper 3.4/Fig. 18]: refine every leaf box whose centre lies in this
    /// axis-aligned box, in model coordinates (with --refine-obb, both sets).
    #[arg(long, help_heading = PAPER, hide_short_help = true, value_name = "X0,Y0,Z0,X1,Y1,Z1", allow_hyphen_values = true)]
    pub(crate) refine_region: Option<String>,

    /// Local modification [paper 3.4/Fig. 18]: levels of slicing below each refined leaf (1
    /// cuts it in two, 2 in up to four, ...; at most 16)
    #[arg(long, help_heading = PAPER, hide_short_help = true, value_name = "K", default_value_t = RefineParams::default().depth.to_string())]
    pub(crate) refine_depth: String,

    /// Write the JSON report to this file.
    #[arg(long, help_heading = OUTPUT, value_name = "FILE.json")]
    pub(crate) report: Option<PathBuf>,

    /// Write the boxes: FILE.json (centre, axes, half-extents, tree ids) or a mesh to look at
    /// (.obj, .off, .ply, .stl, .glb, .gltf). May be given twice.
    #[arg(long, help_heading = OUTPUT, value_name = "FILE")]
    pub(crate) obbs: Vec<PathBuf>,

    /// Print the JSON report on standard output instead of the stage lines.
    #[arg(long, help_heading = OUTPUT)]
    pub(crate) json: bool,

    /// If the cage fails verification, still write it, as OUTPUT with ".FAILED" before the extension.
    #[arg(long, help_heading = OUTPUT, hide_short_help = true)]
    pub(crate) keep_failed: bool,

    /// A cage over --max-vertices (a budget the guarded collapses cannot reach) is a failure:
    /// exit 1 and no cage written, instead of the warning line and the cage.
    #[arg(long, help_heading = OUTPUT, hide_short_help = true, requires = "max_vertices")]
    pub(crate) strict_budget: bool,

    /// Print nothing but errors.
    #[arg(short, long, help_heading = OUTPUT)]
    pub(crate) quiet: bool,

    /// Draw the model, the solids (one colour each) and the cage, seen from the front, the side
    /// and the top, into this PNG (with --levels, ".levelK" goes before the extension).
    #[arg(long, help_heading = OUTPUT, value_name = "FILE.png")]
    pub(crate) preview: Option<PathBuf>,

    /// Width of the preview in pixels (split between the views).
    #[arg(long, help_heading = OUTPUT, hide_short_help = true, default_value_t = PreviewParams::default().width)]
    pub(crate) preview_width: u32,

    /// Height of the preview in pixels.
    #[arg(long, help_heading = OUTPUT, hide_short_help = true, default_value_t = PreviewParams::default().height)]
    pub(crate) preview_height: u32,

    /// The preview's views, left to right, comma-separated (one to four).
    #[arg(
        long,
        help_heading = OUTPUT,
        hide_short_help = true,
        value_enum,
        value_delimiter = ',',
        default_value = "front,side,top"
    )]
    pub(crate) preview_views: Vec<View>,
}

/// The flags that shape the cage: the method, the profile and every parameter of the stages
/// (`generate` takes them, and `batch` passes them on to each `generate` it runs).
#[derive(Args)]
pub(crate) struct PipelineArgs {
    /// Voxel grid resolution: cells along the longest edge of the initial box [ours; the
    /// paper sizes voxels by --voxel-size min-vertex-distance, 2.1]
    #[arg(long, help_heading = SIZE, default_value_t = obbcage::stages::voxel::DEFAULT_RESOLUTION, conflicts_with = "voxel_size")]
    pub(crate) resolution: u32,

    /// Voxel edge length in model units, or "min-vertex-distance" for the paper's rule [paper
    /// 2.1]
    #[arg(long, help_heading = SIZE, hide_short_help = true, value_name = "X|min-vertex-distance")]
    pub(crate) voxel_size: Option<String>,

    /// Improvement: a vertex budget; after the short edges, collapse the shortest edges left,
    /// each guarded, until the cage has at most N vertices (fewer collapses where the guards
    /// refuse; the report says how many were reached) [ours]
    #[arg(long, help_heading = SIZE, value_name = "N")]
    pub(crate) max_vertices: Option<u32>,

    /// Improvement: refine to a size; while the cage has fewer than N vertices, split an edge
    /// at the vertex farthest from the model and move both toward it, each move guarded (fewer
    /// where no split helps; needs the tightening) [ours]
    #[arg(long, help_heading = SIZE, value_name = "N")]
    pub(crate) min_vertices: Option<u32>,

    /// Largest number of voxel grid cells before giving up with an error [ours]
    #[arg(long, help_heading = SIZE, hide_short_help = true, default_value_t = VoxelParams::default().max_cells)]
    pub(crate) max_cells: u64,

    /// A grid over --max-cells: refuse it with an error [ours], or coarsen it to the finest grid
    /// under the cap and say so (the paper profile's default)
    #[arg(long, help_heading = SIZE, hide_short_help = true, value_enum, default_value = "refuse")]
    pub(crate) over_cap: OverCap,

    /// How a mesh of several connected parts is voxelized: one grid per cluster of parts, each
    /// run through the whole pipeline and the cages joined into one [ours; the default], or one
    /// grid over the whole model [paper 2.1; the paper profile's default]. Parts far apart then
    /// get a cage each instead of one box around all
    #[arg(long, help_heading = SIZE, hide_short_help = true, value_enum, default_value = "clusters")]
    pub(crate) parts: PartsArg,

    /// Parts whose bounding spheres are within this many times the larger one's diameter of
    /// each other are one cluster [ours]
    #[arg(long, help_heading = SIZE, hide_short_help = true, value_name = "G", default_value_t = obbcage::stages::voxel::parts::DEFAULT_GAP)]
    pub(crate) parts_gap: f64,

    /// The clusters' grids together hold at most about B * resolution^3 cells; over it, the
    /// small clusters get coarser voxels (never coarser than one grid over the model) [ours]
    #[arg(long, help_heading = SIZE, hide_short_help = true, value_name = "B", default_value_t = obbcage::stages::voxel::parts::DEFAULT_BUDGET)]
    pub(crate) parts_budget: f64,

    /// Improvement: no move of the shrink flow makes a triangle angle under this, degrees [ours]
    #[arg(long, help_heading = QUALITY, value_name = "DEG", default_value_t = ShrinkParams::default().quality_angle_deg)]
    pub(crate) quality_angle: f64,

    /// Improvement: rounds of the shrink flow after the first (each refines the cage again,
    /// shrinks it, simplifies it back, and is kept only if the cage lost volume, or brought an
    /// angle under --quality-angle up to it for at most a tenth more volume); 0 is faster and
    /// looser [ours]
    #[arg(long, help_heading = QUALITY, value_name = "N", default_value_t = ShrinkParams::default().rounds)]
    pub(crate) shrink_rounds: u32,

    /// Improvement: no shrink flow (the vertices moved down the cage volume's gradient, each move
    /// checked exactly, until the cage stops shrinking) [ours]
    #[arg(long, help_heading = QUALITY, hide_short_help = true)]
    pub(crate) no_shrink: bool,

    /// Improvement: do not move cage vertices toward the model [ours]
    #[arg(long, help_heading = QUALITY, hide_short_help = true)]
    pub(crate) no_tighten: bool,

    /// Improvement: vertices moved toward the model stay at least this fraction of the initial
    /// box diagonal away from it [ours]
    #[arg(long, help_heading = QUALITY, hide_short_help = true, default_value_t = ImproveParams::default().tighten_gap_of_diagonal)]
    pub(crate) tighten_gap: f64,

    /// Improvement: do not move vertices to where the cage is loosest (by default, while
    /// splitting an edge at the vertex farthest from the model lets it move nearer, that is
    /// done and the shortest edge elsewhere collapsed: same count, tighter cage) [ours]
    #[arg(long, help_heading = QUALITY, hide_short_help = true)]
    pub(crate) no_rebalance: bool,

    /// Improvement: collapse edges shorter than this fraction of the model's initial box
    /// diagonal, shortest first, each guarded like the needle collapses; 0 turns it off
    /// [ours: fewer cage vertices at the same distances]
    #[arg(long, help_heading = QUALITY, hide_short_help = true, default_value_t = ImproveParams::default().short_edge_of_diagonal)]
    pub(crate) short_edge: f64,

    /// Verification: every cage vertex must be at least this far from the model, in model
    /// units (a cage closer than this fails, after the repairs) [ours]
    #[arg(long, help_heading = QUALITY, hide_short_help = true, default_value_t = VerifyParams::default().min_clearance_model_units)]
    pub(crate) min_clearance: f64,

    /// Report the sampled two-sided Hausdorff distance too (cage surface to model and model to
    /// cage, over the initial box diagonal, within 0.006 of it); adds about 0.2-0.5 s on dense
    /// models
    #[arg(long, help_heading = QUALITY)]
    pub(crate) hausdorff: bool,

    /// Bridged gaps: a gap point is at least this fraction of the model's bounding-box
    /// diagonal from the model (g) [ours]
    #[arg(long, help_heading = QUALITY, hide_short_help = true, default_value_t = GapParams::default().min_gap_of_diagonal)]
    pub(crate) gap_size: f64,

    /// Bridged gaps: the model lies within this fraction of the diagonal on two nearly
    /// opposite sides of a gap point (L) [ours]
    #[arg(long, help_heading = QUALITY, hide_short_help = true, default_value_t = GapParams::default().reach_of_diagonal)]
    pub(crate) gap_reach: f64,

    /// Where the defaults come from: ours, or the paper's method (voxel size by the minimum
    /// vertex distance, the paper's readings, none of our additions but the guards and our T1).
    /// Every other flag given overrides the
    /// profile's value; the [default: ...] shown for each flag is the ours profile's.
    #[arg(long, help_heading = PAPER, value_enum, default_value = "ours")]
    pub(crate) profile: Profile,

    /// Which method makes the cage: the OBB method, or the voxel cage of the paper's Fig. 13 as
    /// a baseline (only the voxel flags apply; the output and report flags as usual, without
    /// --obbs, --levels and --preview)
    #[arg(long, help_heading = PAPER, value_enum, default_value = "obb")]
    pub(crate) method: MethodArg,

    /// Stop splitting when T1 > eta (and T2 > varsigma). Larger: more boxes, a finer cage
    /// [paper 2.3, 3.5; T1 read our way, see docs/method.md]
    #[arg(long, help_heading = PAPER, default_value_t = TreeParams::default().eta)]
    pub(crate) eta: f64,

    /// Stop splitting when T2 = l_min / l_max > varsigma (and T1 > eta). Larger: more boxes, a
    /// finer cage [paper 2.3, 3.5]
    #[arg(long, help_heading = PAPER, default_value_t = TreeParams::default().varsigma)]
    pub(crate) varsigma: f64,

    /// Box splitting rule [paper 2.2, 3.2]
    #[arg(long, help_heading = PAPER, hide_short_help = true, value_enum, default_value = "improved")]
    pub(crate) split_rule: SplitRule,

    /// What f counts at a plane: the smallest connected part of the voxels it crosses
    /// [paper 2.2, the definition; ours], or all of them [paper 2.2, the implementation
    /// paragraph]
    #[arg(long, help_heading = PAPER, hide_short_help = true, value_enum, default_value = "smallest-part")]
    pub(crate) section: SectionReading,

    /// How f is smoothed: "filter" (the (1, 4, 1)/6 filter) [ours], or "fit:K", a least-squares
    /// cubic uniform B-spline with one control point per K samples [paper 2.2]
    #[arg(long, help_heading = PAPER, hide_short_help = true, value_name = "filter|fit:K", default_value = "filter")]
    pub(crate) smoothing: String,

    /// Which maximum the jump at a minimum of f is measured against
    #[arg(long, help_heading = PAPER, hide_short_help = true, value_enum, default_value = "basin")]
    pub(crate) jump: JumpReading,

    /// How T1 of the termination condition is read
    #[arg(long, help_heading = PAPER, hide_short_help = true, value_enum, default_value = "interior-minima")]
    pub(crate) t1: T1Reading,

    /// Growth factor of every box about its centre [paper 2]
    #[arg(long, help_heading = PAPER, hide_short_help = true, default_value_t = TreeParams::default().enlarge)]
    pub(crate) enlarge: f64,

    /// Do not register and merge adjacent boxes [paper 2.4]
    #[arg(long, help_heading = PAPER, hide_short_help = true)]
    pub(crate) no_merge: bool,

    /// Which test decides whether a merged solid is kept
    #[arg(long, help_heading = PAPER, hide_short_help = true, value_enum, default_value = "ours")]
    pub(crate) merge_test: MergeTest,

    /// Merge rule: smallest ratio of the facing faces' areas [paper 2.4]
    #[arg(long, help_heading = PAPER, hide_short_help = true, default_value_t = MergeParams::default().area_ratio)]
    pub(crate) merge_area_ratio: f64,

    /// Merge rule: smallest angle between the facing faces' normals, in degrees [paper 2.4]
    #[arg(long, help_heading = PAPER, hide_short_help = true, default_value_t = MergeParams::default().min_angle_deg)]
    pub(crate) merge_min_angle: f64,

    /// Do not improve the mesh (cap splits, needle collapses, edge flips [paper 2.5], and our
    /// short edges, budget, tightening, refinement and rebalancing)
    #[arg(long, help_heading = PAPER, hide_short_help = true)]
    pub(crate) no_improve: bool,

    /// Improvement: how a cap is removed
    #[arg(long, help_heading = PAPER, hide_short_help = true, value_enum, default_value = "ours")]
    pub(crate) cap_removal: CapRemoval,

    /// Improvement: what decides a needle collapse, before the exact guard
    #[arg(long, help_heading = PAPER, hide_short_help = true, value_enum, default_value = "guard")]
    pub(crate) needle_test: NeedleTest,

    /// Improvement: how many sweeps the needle step makes
    #[arg(long, help_heading = PAPER, hide_short_help = true, value_enum, default_value = "passes")]
    pub(crate) needle_sweeps: NeedleSweeps,

    /// Improvement: a triangle with an angle above this (degrees) is a cap [paper 2.5]
    #[arg(long, help_heading = PAPER, hide_short_help = true, default_value_t = ImproveParams::default().cap_angle_deg)]
    pub(crate) cap_angle: f64,

    /// Improvement: a triangle with shortest/longest edge below this is a needle [paper 2.5]
    #[arg(long, help_heading = PAPER, hide_short_help = true, default_value_t = ImproveParams::default().needle_ratio)]
    pub(crate) needle_ratio: f64,

    /// Improvement: vertices of higher valence get edge flips [paper 2.5]
    #[arg(long, help_heading = PAPER, hide_short_help = true, default_value_t = ImproveParams::default().max_valence)]
    pub(crate) max_valence: u32,

    /// Improvement: angles below this (degrees) at high-valence vertices are flipped [paper
    /// 2.5]
    #[arg(long, help_heading = PAPER, hide_short_help = true, default_value_t = ImproveParams::default().flip_angle_deg)]
    pub(crate) flip_angle: f64,

    /// Threads for the union and the shrink flow: 2 unites two halves of the boxes at once
    /// while the model's search tree is built, and plans the moves of four vertices at once
    /// (with two or more `--levels`, two levels are made at once instead, each on one); the
    /// cage is the same, byte for byte, with any count (at most 2 are used). Default 2
    /// where the machine has two cores or more; `batch` gives each model 1 when it runs
    /// several at once [ours]
    #[arg(long, help_heading = ADVANCED, value_name = "N", default_value_t = default_threads())]
    pub(crate) threads: u32,

    /// Point clouds: the radius, in voxels, of the closing that seals the shell of point voxels
    /// before the inside is found (bridges gaps up to twice as wide); 0 turns it off, at most 8
    /// [ours: the paper does not say how it finds a cloud's inside]
    #[arg(long, help_heading = ADVANCED, hide_short_help = true, value_name = "R", default_value_t = VoxelParams::default().cloud_closing)]
    pub(crate) cloud_closing: u32,

    /// Voxelize an open model as given, without filling its boundary loops first: the inside
    /// then leaks out through the holes and the boxes follow the surface only (by default the
    /// loops are filled for the flood fill, as the paper closes open models, 2.1, 3.7; the
    /// least-area fill of each loop is ours)
    #[arg(long, help_heading = ADVANCED, hide_short_help = true)]
    pub(crate) no_fill_holes: bool,

    /// Smallest jump of the area function (fraction of its maximum) that counts as a shape
    /// change [ours: the paper gives no threshold]
    #[arg(long, help_heading = ADVANCED, hide_short_help = true, default_value_t = TreeParams::default().min_jump)]
    pub(crate) min_jump: f64,

    /// PCA variances closer than this fraction count as equal: the parent's axes are kept
    /// [paper 3.1; the value is ours]
    #[arg(long, help_heading = ADVANCED, hide_short_help = true, default_value_t = TreeParams::default().equal_variance)]
    pub(crate) equal_variance: f64,

    /// Guard: nodes with fewer voxels are not split [ours]
    #[arg(long, help_heading = ADVANCED, hide_short_help = true, default_value_t = TreeParams::default().min_voxels)]
    pub(crate) min_voxels: usize,

    /// Guard: nodes holding less than this fraction of the model's voxels are not split [ours]
    #[arg(long, help_heading = ADVANCED, hide_short_help = true, default_value_t = TreeParams::default().min_share)]
    pub(crate) min_share: f64,

    /// Guard: nodes under --min-share are still split while their voxels fill less than this
    /// fraction of their box [ours]
    #[arg(long, help_heading = ADVANCED, hide_short_help = true, default_value_t = TreeParams::default().min_fill)]
    pub(crate) min_fill: f64,

    /// Termination: a box whose voxels fill less than this fraction of it is split even when
    /// T1 and T2 pass [ours]
    #[arg(long, help_heading = ADVANCED, hide_short_help = true, default_value_t = TreeParams::default().min_stop_fill)]
    pub(crate) min_stop_fill: f64,

    /// Guard: nodes whose longest edge is below this fraction of the root box's are not split
    /// [ours]
    #[arg(long, help_heading = ADVANCED, hide_short_help = true, default_value_t = TreeParams::default().min_length_of_root)]
    pub(crate) min_length: f64,

    /// Guard: nodes at this depth are not split [ours]
    #[arg(long, help_heading = ADVANCED, hide_short_help = true, default_value_t = TreeParams::default().max_depth)]
    pub(crate) max_depth: usize,

    /// Guard: at most this many boxes [ours]
    #[arg(long, help_heading = ADVANCED, hide_short_help = true, default_value_t = TreeParams::default().max_leaves)]
    pub(crate) max_leaves: usize,

    /// Keep the tunnels the union of boxes has beyond the model's genus, instead of filling
    /// them with filler boxes [ours; the paper profile keeps them]
    #[arg(long, help_heading = ADVANCED, hide_short_help = true)]
    pub(crate) keep_handles: bool,

    /// How far a filler box reaches beyond the points it must hold, in voxels [ours]
    #[arg(long, help_heading = ADVANCED, hide_short_help = true, default_value_t = HandleParams::default().pad_voxels)]
    pub(crate) filler_pad: f64,

    /// Improvement: no second cap sweep after the high-valence flips (the paper runs each
    /// operation once) [ours: the sweep removes the caps the collapses and flips made]
    #[arg(long, help_heading = ADVANCED, hide_short_help = true)]
    pub(crate) no_final_cap_sweep: bool,

    /// Improvement: sweeps over the mesh per operation [ours: the paper does not say]
    #[arg(long, help_heading = ADVANCED, hide_short_help = true, default_value_t = ImproveParams::default().passes)]
    pub(crate) improve_passes: u32,

    /// How many times a failed cage is repaired (merges undone, then boxes grown, union redone)
    /// before giving up [ours]
    #[arg(long, help_heading = ADVANCED, hide_short_help = true, default_value_t = RepairParams::default().attempts)]
    pub(crate) repair_attempts: usize,

    /// Relative growth of the boxes per repair attempt [ours]
    #[arg(long, help_heading = ADVANCED, hide_short_help = true, default_value_t = RepairParams::default().growth)]
    pub(crate) repair_growth: f64,
}

/// The parameters of a run: the profile's ([`Profile`]), then every flag given on the command
/// line (`matches`, the `generate` subcommand's) in its place, one flag to one field.
pub(crate) fn params(args: &PipelineArgs, matches: &ArgMatches) -> Result<CageParams, Failure> {
    let given = |id: &str| matches.value_source(id) == Some(ValueSource::CommandLine);
    let mut p = match args.profile {
        Profile::Ours => CageParams::ours(),
        Profile::Paper => CageParams::paper(),
    };
    if given("resolution") {
        p.voxel.size = VoxelSize::Resolution(args.resolution);
    }
    if let Some(s) = args.voxel_size.as_deref() {
        p.voxel.size = match s {
            "min-vertex-distance" => VoxelSize::MinVertexDistance,
            _ => VoxelSize::ModelUnits(s.parse::<f64>().map_err(|_| {
                Failure::input(format!(
                    "--voxel-size {s:?} is neither a number nor \"min-vertex-distance\""
                ))
            })?),
        };
    }
    macro_rules! flags {
        ($($id:literal => $field:expr, $value:expr;)*) => {
            $(if given($id) { $field = $value; })*
        };
    }
    if given("smoothing") {
        p.tree.smoothing = match args.smoothing.as_str() {
            "filter" => Smoothing::Filter,
            s => match s.strip_prefix("fit:").map(str::parse::<u32>) {
                Some(Ok(k)) if k >= 1 => Smoothing::LeastSquares {
                    samples_per_control: k,
                },
                _ => {
                    return Err(Failure::input(format!(
                        "--smoothing {s:?}: expected \"filter\" or \"fit:K\" with K >= 1 samples per control point"
                    )))
                }
            },
        };
    }
    if given("parts") || given("parts_gap") || given("parts_budget") {
        let (gap, budget) = match p.voxel.parts {
            Parts::Clusters { gap, budget } => (gap, budget),
            Parts::OneGrid => (parts::DEFAULT_GAP, parts::DEFAULT_BUDGET),
        };
        let clusters = if given("parts") {
            args.parts == PartsArg::Clusters
        } else {
            true
        };
        if !clusters && (given("parts_gap") || given("parts_budget")) {
            return Err(Failure::input(
                "--parts-gap and --parts-budget shape the clusters of --parts clusters: drop them with --parts one-grid",
            ));
        }
        p.voxel.parts = if clusters {
            Parts::Clusters {
                gap: if given("parts_gap") {
                    args.parts_gap
                } else {
                    gap
                },
                budget: if given("parts_budget") {
                    args.parts_budget
                } else {
                    budget
                },
            }
        } else {
            Parts::OneGrid
        };
        p.voxel
            .parts
            .validate()
            .map_err(|e| Failure::input(format!("--parts-gap or --parts-budget: {e}")))?;
    }
    let (v, t, m, i) = (&mut p.voxel, &mut p.tree, &mut p.merge, &mut p.improve);
    flags! {
        "max_cells" => v.max_cells, args.max_cells;
        "cloud_closing" => v.cloud_closing, args.cloud_closing;
        "no_fill_holes" => v.fill_holes, false;
        "over_cap" => v.over_cap, args.over_cap;
        "split_rule" => t.split_rule, args.split_rule;
        "section" => t.section, args.section;
        "jump" => t.jump, args.jump;
        "t1" => t.t1, args.t1;
        "eta" => t.eta, args.eta;
        "varsigma" => t.varsigma, args.varsigma;
        "enlarge" => t.enlarge, args.enlarge;
        "min_jump" => t.min_jump, args.min_jump;
        "equal_variance" => t.equal_variance, args.equal_variance;
        "min_voxels" => t.min_voxels, args.min_voxels;
        "min_share" => t.min_share, args.min_share;
        "min_length" => t.min_length_of_root, args.min_length;
        "min_fill" => t.min_fill, args.min_fill;
        "min_stop_fill" => t.min_stop_fill, args.min_stop_fill;
        "max_depth" => t.max_depth, args.max_depth;
        "max_leaves" => t.max_leaves, args.max_leaves;
        "no_merge" => m.enabled, false;
        "merge_test" => m.test, args.merge_test;
        "cap_removal" => i.cap_removal, args.cap_removal;
        "needle_test" => i.needle_test, args.needle_test;
        "needle_sweeps" => i.needle_sweeps, args.needle_sweeps;
        "no_final_cap_sweep" => i.final_cap_sweep, false;
        "merge_area_ratio" => m.area_ratio, args.merge_area_ratio;
        "merge_min_angle" => m.min_angle_deg, args.merge_min_angle;
        "keep_handles" => p.handles.enabled, false;
        "filler_pad" => p.handles.pad_voxels, args.filler_pad;
        "no_improve" => i.enabled, false;
        "cap_angle" => i.cap_angle_deg, args.cap_angle;
        "needle_ratio" => i.needle_ratio, args.needle_ratio;
        "max_valence" => i.max_valence, args.max_valence;
        "flip_angle" => i.flip_angle_deg, args.flip_angle;
        "improve_passes" => i.passes, args.improve_passes;
        "short_edge" => i.short_edge_of_diagonal, args.short_edge;
        "max_vertices" => i.max_vertices, args.max_vertices;
        "min_vertices" => i.min_vertices, args.min_vertices;
        "tighten_gap" => i.tighten_gap_of_diagonal, args.tighten_gap;
        "repair_attempts" => p.repair.attempts, args.repair_attempts;
        "repair_growth" => p.repair.growth, args.repair_growth;
        "min_clearance" => p.verify.min_clearance_model_units, args.min_clearance;
        "hausdorff" => p.verify.hausdorff, true;
        "gap_size" => p.verify.gaps.min_gap_of_diagonal, args.gap_size;
        "gap_reach" => p.verify.gaps.reach_of_diagonal, args.gap_reach;
    }
    // The moves toward the model: the shrink flow's settings where it runs, then the flags that
    // turn parts of it off, each on what the profile and the flags before it left.
    let tightening = &mut p.improve.tightening;
    if let Some(shrink) = tightening.shrink_mut() {
        if given("quality_angle") {
            shrink.quality_angle_deg = args.quality_angle;
        }
        if given("shrink_rounds") {
            shrink.rounds = args.shrink_rounds;
        }
    }
    if given("no_rebalance") {
        *tightening = tightening.clone().without_rebalance();
    }
    if given("no_shrink") {
        *tightening = tightening.clone().without_shrink();
    }
    if given("no_tighten") {
        *tightening = Tightening::Off;
    }
    // Not a method parameter: the default is the machine's, not the profile's.
    p.execution.threads = args.threads;
    p.execution.control.cancel = Some(crate::interrupt());
    Ok(p)
}

/// Two threads for the shrink flow where the machine has two cores or more, else one.
fn default_threads() -> u32 {
    obbcage::Execution::default_threads()
}

/// Parses `--levels` (ETA,VARSIGMA pairs separated by ':') and checks each level's thresholds
/// as the tree will, before any work.
pub(crate) fn parse_levels(spec: &str, params: &CageParams) -> Result<Vec<(f64, f64)>, Failure> {
    let bad = |why: String| {
        Failure::input(format!(
            "--levels {spec:?}: {why}; expected ETA,VARSIGMA pairs separated by ':', e.g. 0.75,0.3:0.8,0.6"
        ))
    };
    let out_of_range = |why: String| Failure::input(format!("--levels {spec:?}: {why}"));
    if spec.trim().is_empty() {
        return Err(bad("no level given".into()));
    }
    spec.split(':')
        .enumerate()
        .map(|(k, level)| {
            let numbers: Vec<&str> = level.split(',').map(str::trim).collect();
            let &[eta, varsigma] = &numbers[..] else {
                return Err(bad(format!(
                    "level {k} {level:?} is not one ETA,VARSIGMA pair"
                )));
            };
            let number = |s: &str| {
                s.parse::<f64>()
                    .map_err(|_| bad(format!("level {k}: {s:?} is not a number")))
            };
            let pair = (number(eta)?, number(varsigma)?);
            // Other tree parameters out of range are the library's to report, not the level's.
            if params.tree.validate().is_ok() {
                params
                    .with_level(pair)
                    .tree
                    .validate()
                    .map_err(|e| out_of_range(format!("level {k}: {e}")))?;
            }
            Ok(pair)
        })
        .collect()
}

/// The local modification the refine flags ask for (paper 3.4, Fig. 18), one flag to one field
/// of [`RefineParams`]; `matches` tells whether --refine-depth was given.
pub(crate) fn refine_params(
    args: &GenerateArgs,
    matches: &ArgMatches,
) -> Result<RefineParams, Failure> {
    let leaves = args
        .refine_obb
        .iter()
        .map(|id| {
            id.trim().parse::<usize>().map_err(|_| {
                Failure::input(format!(
                    "--refine-obb {id:?} is not a leaf id: expected the `id` of an entry of `boxes` in --obbs FILE.json"
                ))
            })
        })
        .collect::<Result<Vec<usize>, Failure>>()?;
    let region = args
        .refine_region
        .as_deref()
        .map(|spec| {
            let bad = || {
                Failure::input(format!(
                    "--refine-region {spec:?}: expected six numbers X0,Y0,Z0,X1,Y1,Z1, the lower and upper corners of a box in model coordinates"
                ))
            };
            let numbers = spec
                .split(',')
                .map(|x| x.trim().parse::<f64>().map_err(|_| bad()))
                .collect::<Result<Vec<f64>, Failure>>()?;
            match numbers[..] {
                [x0, y0, z0, x1, y1, z1] => Ok([[x0, y0, z0], [x1, y1, z1]]),
                _ => Err(bad()),
            }
        })
        .transpose()?;
    let depth = args.refine_depth.trim().parse::<usize>().map_err(|_| {
        Failure::input(format!(
            "--refine-depth {:?} is not a whole number of levels (1 to 16)",
            args.refine_depth
        ))
    })?;
    let refine = RefineParams {
        leaves,
        region,
        depth,
    };
    if refine.is_empty() && matches.value_source("refine_depth") == Some(ValueSource::CommandLine) {
        return Err(Failure::input(
            "--refine-depth needs --refine-obb or --refine-region: which leaves to refine",
        ));
    }
    refine
        .validate()
        .map_err(|e| Failure::input(format!("--refine-depth or --refine-region: {e}")))?;
    Ok(refine)
}
