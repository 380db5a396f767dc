//! `obbcage`: the command-line tool. Only this file prints, reads arguments and sets exit codes.

use clap::{Args, Parser, Subcommand, ValueEnum};
use obbcage::improve::ImproveParams;
use obbcage::io::{self, Format};
use obbcage::merge::MergeParams;
use obbcage::mesh::Mesh;
use obbcage::preview::{self, PreviewParams, View};
use obbcage::report::{obbs_json, solids_mesh, LevelEntry, LevelsReport, Report};
use obbcage::tree::{SplitRule, TreeParams};
use obbcage::verify::VerifyParams;
use obbcage::voxel::{VoxelParams, VoxelSize};
use obbcage::{generate_cage, generate_levels, Cage, CageParams, Error, RepairParams};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// Exit code for bad input or parameters.
const EXIT_INPUT: u8 = 2;
/// Exit code for a cage that failed verification, or an internal failure.
const EXIT_FAILED: u8 = 1;

#[derive(Parser)]
#[command(
    name = "obbcage",
    version,
    about = "Automatic cage generation by improved OBBs (Xian, Lin, Gao 2012)"
)]
#[command(
    long_about = "Turns a dense closed triangle mesh into a coarse closed cage for cage-based \
deformation (Mean Value / Green coordinates, Blender's Mesh Deform). Every cage written has been \
checked exactly: closed, oriented 2-manifold, no self-intersection, model strictly inside."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Generate a verified cage for a mesh (OBJ, OFF, PLY or STL).
    #[command(
        after_help = "Example:\n  obbcage generate models/homer.off -o homer.cage.obj --report homer.json --obbs homer.obbs.obj"
    )]
    Generate(GenerateArgs),
}

#[derive(Clone, Copy, ValueEnum)]
enum SplitRuleArg {
    /// Split where the minimum cross-section jumps most (paper 2.2).
    Improved,
    /// Split the longest axis at the barycentre (Gottschalk et al. 1996).
    Original,
}

#[derive(Clone, Copy, ValueEnum)]
enum ViewArg {
    /// From +z: x to the right, y up.
    Front,
    /// From +x: -z to the right, y up.
    Side,
    /// From +y, looking down: x to the right, -z up.
    Top,
}

#[derive(Args)]
struct GenerateArgs {
    /// The model: a closed triangle or polygon mesh (.obj, .off, .ply, .stl).
    model: PathBuf,

    /// Where to write the cage; the format follows the extension (.obj, .off, .ply, .stl).
    /// Default: MODEL's file stem + ".cage.obj" in the current directory.
    #[arg(short, long)]
    output: Option<PathBuf>,

    /// Voxel grid resolution: cells along the longest edge of the initial box (paper 2.1).
    #[arg(long, default_value_t = obbcage::voxel::DEFAULT_RESOLUTION, conflicts_with = "voxel_size")]
    resolution: u32,

    /// Voxel edge length in model units, or "min-vertex-distance" for the paper's rule (2.1).
    #[arg(long, value_name = "X|min-vertex-distance")]
    voxel_size: Option<String>,

    /// Largest number of voxel grid cells before giving up with an error.
    #[arg(long, default_value_t = VoxelParams::default().max_cells)]
    max_cells: u64,

    /// Box splitting rule (paper 2.2, 3.2).
    #[arg(long, value_enum, default_value = "improved")]
    split_rule: SplitRuleArg,

    /// Stop splitting when T1 = min f / max f > eta (and T2 > varsigma) (paper 2.3). Larger:
    /// more boxes, a finer cage.
    #[arg(long, default_value_t = TreeParams::default().eta)]
    eta: f64,

    /// Stop splitting when T2 = l_min / l_max > varsigma (and T1 > eta) (paper 2.3). Larger:
    /// more boxes, a finer cage.
    #[arg(long, default_value_t = TreeParams::default().varsigma)]
    varsigma: f64,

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
    #[arg(long, value_name = "ETA,VS:ETA,VS:...", conflicts_with_all = ["eta", "varsigma"])]
    levels: Option<String>,

    /// Growth factor of every box about its centre (paper 2).
    #[arg(long, default_value_t = TreeParams::default().enlarge)]
    enlarge: f64,

    /// Smallest jump of the area function (fraction of its maximum) that counts as a shape change.
    #[arg(long, default_value_t = TreeParams::default().min_jump)]
    min_jump: f64,

    /// PCA variances closer than this fraction count as equal: the parent's axes are kept (3.1).
    #[arg(long, default_value_t = TreeParams::default().equal_variance)]
    equal_variance: f64,

    /// Guard: nodes with fewer voxels are not split.
    #[arg(long, default_value_t = TreeParams::default().min_voxels)]
    min_voxels: usize,

    /// Guard: nodes holding less than this fraction of the model's voxels are not split.
    #[arg(long, default_value_t = TreeParams::default().min_share)]
    min_share: f64,

    /// Guard: nodes under --min-share are still split while their voxels fill less than this
    /// fraction of their box.
    #[arg(long, default_value_t = TreeParams::default().min_fill)]
    min_fill: f64,

    /// Termination: a box whose voxels fill less than this fraction of it is split even when
    /// T1 and T2 pass (our addition to paper 2.3)
    #[arg(long, default_value_t = TreeParams::default().min_stop_fill)]
    min_stop_fill: f64,

    /// Guard: nodes whose longest edge is below this fraction of the root box's are not split.
    #[arg(long, default_value_t = TreeParams::default().min_length)]
    min_length: f64,

    /// Guard: nodes at this depth are not split.
    #[arg(long, default_value_t = TreeParams::default().max_depth)]
    max_depth: usize,

    /// Guard: at most this many boxes.
    #[arg(long, default_value_t = TreeParams::default().max_leaves)]
    max_leaves: usize,

    /// Do not register and merge adjacent boxes (paper 2.4).
    #[arg(long)]
    no_merge: bool,

    /// Merge rule: smallest ratio of the facing faces' areas (paper 2.4).
    #[arg(long, default_value_t = MergeParams::default().area_ratio)]
    merge_area_ratio: f64,

    /// Merge rule: smallest angle between the facing faces' normals, in degrees (paper 2.4).
    #[arg(long, default_value_t = MergeParams::default().min_angle_deg)]
    merge_min_angle: f64,

    /// Do not improve the mesh (cap splits, needle collapses, edge flips; paper 2.5).
    #[arg(long)]
    no_improve: bool,

    /// Improvement: a triangle with an angle above this (degrees) is a cap (paper 2.5).
    #[arg(long, default_value_t = ImproveParams::default().cap_angle_deg)]
    cap_angle: f64,

    /// Improvement: a triangle with shortest/longest edge below this is a needle (paper 2.5).
    #[arg(long, default_value_t = ImproveParams::default().needle_ratio)]
    needle_ratio: f64,

    /// Improvement: vertices of higher valence get edge flips (paper 2.5).
    #[arg(long, default_value_t = ImproveParams::default().max_valence)]
    max_valence: u32,

    /// Improvement: angles below this (degrees) at high-valence vertices are flipped (paper 2.5).
    #[arg(long, default_value_t = ImproveParams::default().flip_angle_deg)]
    flip_angle: f64,

    /// Improvement: collapse edges shorter than this fraction of the model's initial box
    /// diagonal, shortest first, each guarded like the needle collapses; 0 turns it off
    /// (our addition to paper 2.5: fewer cage vertices at the same distances)
    #[arg(long, default_value_t = ImproveParams::default().short_edge)]
    short_edge: f64,

    /// Improvement: a vertex budget; after the short edges, collapse the shortest edges left,
    /// each guarded, until the cage has at most N vertices (fewer collapses where the guards
    /// refuse; the report says how many were reached)
    #[arg(long, value_name = "N")]
    max_vertices: Option<u32>,

    /// Improvement: refine to a size; while the cage has fewer than N vertices, split an edge
    /// at the vertex farthest from the model and move both toward it, each move guarded (fewer
    /// where no split helps; needs the tightening)
    #[arg(long, value_name = "N")]
    min_vertices: Option<u32>,

    /// Improvement: do not move vertices to where the cage is loosest (by default, while
    /// splitting an edge at the vertex farthest from the model lets it move nearer, that is
    /// done and the shortest edge elsewhere collapsed: same count, tighter cage)
    #[arg(long)]
    no_rebalance: bool,

    /// Improvement: do not move cage vertices toward the model (our addition to paper 2.5)
    #[arg(long)]
    no_tighten: bool,

    /// Improvement: vertices moved toward the model stay at least this fraction of the initial
    /// box diagonal away from it
    #[arg(long, default_value_t = ImproveParams::default().tighten_gap)]
    tighten_gap: f64,

    /// Verification: every cage vertex must be at least this far from the model, in model
    /// units (a cage closer than this fails, after the repairs); default 0
    #[arg(long, default_value_t = 0.0)]
    min_clearance: f64,

    /// Report the sampled two-sided Hausdorff distance too (cage surface to model and model to
    /// cage, over the initial box diagonal, within 0.006 of it); adds about 0.2-0.5 s on dense
    /// models
    #[arg(long)]
    hausdorff: bool,

    /// Improvement: sweeps over the mesh per operation.
    #[arg(long, default_value_t = ImproveParams::default().passes)]
    improve_passes: u32,

    /// How many times a failed cage is repaired (boxes grown, union redone) before giving up.
    #[arg(long, default_value_t = RepairParams::default().attempts)]
    repair_attempts: usize,

    /// Relative growth of the boxes per repair attempt.
    #[arg(long, default_value_t = RepairParams::default().growth)]
    repair_growth: f64,

    /// Write the JSON report to this file.
    #[arg(long, value_name = "FILE.json")]
    report: Option<PathBuf>,

    /// Write the boxes: FILE.json (centre, axes, half-extents, tree ids) or a mesh to look at
    /// (.obj, .off, .ply, .stl). May be given twice.
    #[arg(long, value_name = "FILE")]
    obbs: Vec<PathBuf>,

    /// Print the JSON report on standard output instead of the stage lines.
    #[arg(long)]
    json: bool,

    /// If the cage fails verification, still write it, as OUTPUT with ".FAILED" before the extension.
    #[arg(long)]
    keep_failed: bool,

    /// Print nothing but errors.
    #[arg(short, long)]
    quiet: bool,

    /// Draw the model, the solids (one colour each) and the cage, seen from the front, the side
    /// and the top, into this PNG (with --levels, ".levelK" goes before the extension).
    #[arg(long, value_name = "FILE.png")]
    preview: Option<PathBuf>,

    /// Width of the preview in pixels (split between the views).
    #[arg(long, default_value_t = PreviewParams::default().width)]
    preview_width: u32,

    /// Height of the preview in pixels.
    #[arg(long, default_value_t = PreviewParams::default().height)]
    preview_height: u32,

    /// The preview's views, left to right, comma-separated (one to four).
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "front,side,top"
    )]
    preview_views: Vec<ViewArg>,
}

/// A message and the exit code it goes with.
struct Failure {
    code: u8,
    message: String,
}

impl Failure {
    fn input(message: impl Into<String>) -> Failure {
        Failure {
            code: EXIT_INPUT,
            message: message.into(),
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Generate(args) => generate(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("obbcage: error: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}

fn params(args: &GenerateArgs) -> Result<CageParams, Failure> {
    let size = match args.voxel_size.as_deref() {
        None => VoxelSize::Resolution(args.resolution),
        Some("min-vertex-distance") => VoxelSize::MinVertexDistance,
        Some(s) => match s.parse::<f64>() {
            Ok(x) => VoxelSize::Absolute(x),
            Err(_) => {
                return Err(Failure::input(format!(
                    "--voxel-size {s:?} is neither a number nor \"min-vertex-distance\""
                )))
            }
        },
    };
    Ok(CageParams {
        voxel: VoxelParams {
            size,
            max_cells: args.max_cells,
        },
        tree: TreeParams {
            split_rule: match args.split_rule {
                SplitRuleArg::Improved => SplitRule::Improved,
                SplitRuleArg::Original => SplitRule::Original,
            },
            eta: args.eta,
            varsigma: args.varsigma,
            enlarge: args.enlarge,
            min_jump: args.min_jump,
            equal_variance: args.equal_variance,
            min_voxels: args.min_voxels,
            min_share: args.min_share,
            min_length: args.min_length,
            min_fill: args.min_fill,
            min_stop_fill: args.min_stop_fill,
            max_depth: args.max_depth,
            max_leaves: args.max_leaves,
        },
        merge: MergeParams {
            enabled: !args.no_merge,
            area_ratio: args.merge_area_ratio,
            min_angle_deg: args.merge_min_angle,
        },
        improve: ImproveParams {
            enabled: !args.no_improve,
            cap_angle_deg: args.cap_angle,
            needle_ratio: args.needle_ratio,
            max_valence: args.max_valence,
            flip_angle_deg: args.flip_angle,
            passes: args.improve_passes,
            short_edge: args.short_edge,
            max_vertices: args.max_vertices,
            min_vertices: args.min_vertices,
            rebalance: !args.no_rebalance,
            tighten: !args.no_tighten,
            tighten_gap: args.tighten_gap,
        },
        repair: RepairParams {
            attempts: args.repair_attempts,
            growth: args.repair_growth,
        },
        verify: VerifyParams {
            min_clearance: args.min_clearance,
            hausdorff: args.hausdorff,
        },
    })
}

/// Refuses an output that would overwrite the input or that has no known format, before any work.
fn check_output(path: &Path, model: &Path, what: &str, json_ok: bool) -> Result<(), Failure> {
    let is_json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    if !(json_ok && is_json) && Format::from_path(path).is_err() {
        let expected = if json_ok {
            ".json, .obj, .off, .ply or .stl"
        } else {
            ".obj, .off, .ply or .stl"
        };
        return Err(Failure::input(format!(
            "{}: unknown {what} format (expected {expected})",
            path.display()
        )));
    }
    check_output_path(path, model, what)
}

/// Refuses an output path that names the input model.
fn check_output_path(path: &Path, model: &Path, what: &str) -> Result<(), Failure> {
    let same = match (path.canonicalize(), model.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same {
        return Err(Failure::input(format!(
            "{}: the {what} would overwrite the input model",
            path.display()
        )));
    }
    Ok(())
}

fn default_output(model: &Path) -> PathBuf {
    let stem = model
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into());
    PathBuf::from(format!("{stem}.cage.obj"))
}

fn failed_name(output: &Path) -> PathBuf {
    let stem = output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = output
        .extension()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "obj".into());
    output.with_file_name(format!("{stem}.FAILED.{ext}"))
}

/// Parses `--levels` (ETA,VARSIGMA pairs separated by ':') and checks each level's thresholds
/// as the tree will, before any work.
fn parse_levels(spec: &str, params: &CageParams) -> Result<Vec<(f64, f64)>, Failure> {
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

/// `path` with ".levelK" before its extension: the file of level `k` of `--levels`.
fn level_path(path: &Path, k: usize) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    match path.extension() {
        Some(ext) => path.with_file_name(format!("{stem}.level{k}.{}", ext.to_string_lossy())),
        None => path.with_file_name(format!("{stem}.level{k}")),
    }
}

/// The files one cage goes to.
struct Targets {
    cage: PathBuf,
    obbs: Vec<PathBuf>,
    preview: Option<PathBuf>,
}

/// What the files are made from, beside the cage: the model and how to draw the preview.
struct Sources<'a> {
    model: &'a Mesh,
    preview: &'a PreviewParams,
}

fn library_failure(model: &Path, e: Error) -> Failure {
    Failure {
        code: if e.is_input_error() {
            EXIT_INPUT
        } else {
            EXIT_FAILED
        },
        message: format!("{}: {e}", model.display()),
    }
}

fn write_failure(e: io::WriteError) -> Failure {
    Failure {
        code: EXIT_FAILED,
        message: e.to_string(),
    }
}

/// Writes a verified cage, its boxes and its preview, each file atomically. The preview is
/// drawn before anything is written, so that no step can fail between two outputs.
fn write_cage(
    cage: &Cage,
    targets: &Targets,
    sources: &Sources,
    say: &impl Fn(String),
) -> Result<(), Failure> {
    let t = Instant::now();
    let picture = match &targets.preview {
        Some(p) => Some((p, draw(sources.model, cage, sources.preview)?)),
        None => None,
    };
    let draw_time = t.elapsed().as_secs_f64();
    io::write_mesh(&targets.cage, &cage.mesh).map_err(write_failure)?;
    for o in &targets.obbs {
        if o.extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"))
        {
            io::write_atomic(o, obbs_json(cage).as_bytes()).map_err(write_failure)?;
        } else {
            io::write_mesh(o, &solids_mesh(&cage.solids)).map_err(write_failure)?;
        }
    }
    if let Some((p, png)) = &picture {
        io::write_atomic(p, png).map_err(write_failure)?;
        let params = sources.preview;
        say(format!(
            "preview   {}: {} x {} pixels, {} view(s), {} KB  ({:.3} s)",
            p.display(),
            params.width,
            params.height,
            params.views.len(),
            png.len().div_ceil(1024),
            draw_time
        ));
    }
    Ok(())
}

/// Writes a failed cage, and its preview if one was asked for, under names that say so
/// (`--keep-failed`); returns the phrase naming them.
fn keep_failed(cage: &Cage, targets: &Targets, sources: &Sources) -> Result<String, Failure> {
    let path = failed_name(&targets.cage);
    let picture = match &targets.preview {
        Some(p) => Some((failed_name(p), draw(sources.model, cage, sources.preview)?)),
        None => None,
    };
    io::write_mesh(&path, &cage.mesh).map_err(write_failure)?;
    let mut kept = path.display().to_string();
    if let Some((p, png)) = picture {
        io::write_atomic(&p, &png).map_err(write_failure)?;
        kept = format!("{kept}, and its preview, as {}", p.display());
    }
    Ok(kept)
}

/// The preview of `cage` as the bytes of a PNG file.
fn draw(model: &Mesh, cage: &Cage, params: &PreviewParams) -> Result<Vec<u8>, Failure> {
    let image = preview::render_cage(model, cage, params).map_err(|e| Failure {
        code: EXIT_FAILED,
        message: format!("preview: {e}"),
    })?;
    Ok(image.encode_png())
}

fn generate(args: &GenerateArgs) -> Result<(), Failure> {
    let params = params(args)?;
    let levels = args
        .levels
        .as_deref()
        .map(|spec| parse_levels(spec, &params))
        .transpose()?;
    let output = args
        .output
        .clone()
        .unwrap_or_else(|| default_output(&args.model));
    // One set of files per cage: the names as given, or with ".levelK" for each level.
    let targets: Vec<Targets> = match &levels {
        None => vec![Targets {
            cage: output,
            obbs: args.obbs.clone(),
            preview: args.preview.clone(),
        }],
        Some(levels) => (0..levels.len())
            .map(|k| Targets {
                cage: level_path(&output, k),
                obbs: args.obbs.iter().map(|o| level_path(o, k)).collect(),
                preview: args.preview.as_ref().map(|p| level_path(p, k)),
            })
            .collect(),
    };
    for t in &targets {
        check_output(&t.cage, &args.model, "cage", false)?;
        for o in &t.obbs {
            check_output(o, &args.model, "OBB output", true)?;
        }
    }
    let preview_params = PreviewParams {
        width: args.preview_width,
        height: args.preview_height,
        views: args
            .preview_views
            .iter()
            .map(|v| match v {
                ViewArg::Front => View::Front,
                ViewArg::Side => View::Side,
                ViewArg::Top => View::Top,
            })
            .collect(),
        ..Default::default()
    };
    if let Some(p) = &args.preview {
        preview::check_png_path(p).map_err(|e| Failure::input(e.to_string()))?;
        preview_params
            .validate()
            .map_err(|e| Failure::input(format!("{}: {e}", p.display())))?;
        for t in &targets {
            check_output_path(t.preview.as_ref().unwrap_or(p), &args.model, "preview")?;
        }
    }
    if let Some(r) = &args.report {
        if !r
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"))
        {
            return Err(Failure::input(format!(
                "{}: the report is JSON; name it FILE.json",
                r.display()
            )));
        }
        check_output(r, &args.model, "report", true)?;
    }
    let say = |line: String| {
        if !args.quiet && !args.json {
            eprintln!("{line}");
        }
    };

    let t = Instant::now();
    let model = io::read_mesh(&args.model).map_err(|e| Failure::input(e.to_string()))?;
    say(format!(
        "load      {}: {} vertices, {} triangles  ({:.3} s)",
        args.model.display(),
        model.positions().len(),
        model.triangles().len(),
        t.elapsed().as_secs_f64()
    ));

    let sources = Sources {
        model: &model,
        preview: &preview_params,
    };
    match levels {
        None => generate_one(args, &sources, &params, &targets[0], &say),
        Some(levels) => generate_hierarchy(args, &sources, &params, &levels, &targets, &say),
    }
}

/// One cage: written when verified, else exit 1 (and the failed cage kept on request).
fn generate_one(
    args: &GenerateArgs,
    sources: &Sources,
    params: &CageParams,
    targets: &Targets,
    say: &impl Fn(String),
) -> Result<(), Failure> {
    let input = args.model.display().to_string();
    let cage = match generate_cage(sources.model, params) {
        Ok(cage) => cage,
        Err(Error::Unverified {
            attempts,
            failures,
            cage,
        }) => {
            print_voxelize(&cage, say);
            print_stages(&cage, say);
            let mut message = format!(
                "the cage failed verification after {attempts} repair attempts ({}); no cage was written",
                failures.join(", ")
            );
            if args.keep_failed {
                let kept = keep_failed(&cage, targets, sources)?;
                message = format!("{message} except the failed cage, kept as {kept}");
            }
            // The report says why, for scripts: `passed` false, the failures, no output.
            emit_report(args, &Report::new(&cage, params, &input, None))?;
            if args.report.is_some() {
                message = format!("{message}; the report says why");
            }
            return Err(Failure {
                code: EXIT_FAILED,
                message,
            });
        }
        Err(e) => return Err(library_failure(&args.model, e)),
    };
    print_voxelize(&cage, say);
    print_stages(&cage, say);
    write_cage(&cage, targets, sources, say)?;
    let out_name = targets.cage.display().to_string();
    emit_report(args, &Report::new(&cage, params, &input, Some(&out_name)))?;
    print_wrote(&cage, &targets.cage, say);
    Ok(())
}

/// Writes `report` to `--report FILE.json` and prints it with `--json`.
fn emit_report(args: &GenerateArgs, report: &impl serde::Serialize) -> Result<(), Failure> {
    let text = serde_json::to_string_pretty(report).expect("plain data serializes");
    if let Some(r) = &args.report {
        io::write_atomic(r, text.as_bytes()).map_err(write_failure)?;
    }
    if args.json {
        println!("{text}");
    }
    Ok(())
}

/// Hierarchical cages (`--levels`): one voxelization, one cage per level. Each verified level
/// is written; a failed level gets no file (but its `.FAILED` one with --keep-failed), and
/// makes the exit code 1 once the others are written.
fn generate_hierarchy(
    args: &GenerateArgs,
    sources: &Sources,
    params: &CageParams,
    levels: &[(f64, f64)],
    targets: &[Targets],
    say: &impl Fn(String),
) -> Result<(), Failure> {
    let start = Instant::now();
    let run = generate_levels(sources.model, params, levels)
        .map_err(|e| library_failure(&args.model, e))?;
    let v = run.voxelized.voxels();
    say(format!(
        "voxelize  {} x {} x {} cells of {:.4}: {} feature, {} inner, shared by {} levels  ({:.3} s)",
        v.dims[0],
        v.dims[1],
        v.dims[2],
        v.size,
        v.feature_count,
        v.inner_count,
        levels.len(),
        run.voxelized.seconds()
    ));
    let input = args.model.display().to_string();
    let names: Vec<String> = targets
        .iter()
        .map(|t| t.cage.display().to_string())
        .collect();
    let mut entries = Vec::new();
    let mut failed = Vec::new();
    for (k, (result, &(eta, varsigma))) in run.cages.iter().zip(levels).enumerate() {
        say(format!(
            "level {k}   eta {eta}, varsigma {varsigma} -> {}",
            names[k]
        ));
        let level_params = params.with_level((eta, varsigma));
        let mut entry = LevelEntry {
            level: k,
            eta,
            varsigma,
            error: None,
            report: None,
        };
        match result {
            Ok(cage) => {
                print_stages(cage, say);
                write_cage(cage, &targets[k], sources, say)?;
                print_wrote(cage, &targets[k].cage, say);
                entry.report = Some(Report::new(cage, &level_params, &input, Some(&names[k])));
            }
            Err(Error::Unverified {
                attempts,
                failures,
                cage,
            }) => {
                print_stages(cage, say);
                let mut message = format!(
                    "level {k} (eta {eta}, varsigma {varsigma}) failed verification after {attempts} repair attempts ({}), not written",
                    failures.join(", ")
                );
                if args.keep_failed {
                    let kept = keep_failed(cage, &targets[k], sources)?;
                    message = format!("{message} but kept as {kept}");
                }
                entry.error = Some(message.clone());
                entry.report = Some(Report::new(cage, &level_params, &input, None));
                failed.push(message);
            }
            Err(e) => {
                let message = format!("level {k} (eta {eta}, varsigma {varsigma}): {e}");
                entry.error = Some(message.clone());
                failed.push(message);
            }
        }
        entries.push(entry);
    }
    emit_report(
        args,
        &LevelsReport {
            input: &input,
            voxelize_seconds: run.voxelized.seconds(),
            total_seconds: start.elapsed().as_secs_f64(),
            levels: entries,
        },
    )?;
    say(format!(
        "levels    {} of {} cages verified and written  ({:.3} s)",
        levels.len() - failed.len(),
        levels.len(),
        start.elapsed().as_secs_f64()
    ));
    if failed.is_empty() {
        Ok(())
    } else {
        Err(Failure {
            code: EXIT_FAILED,
            message: format!("{}: {}", args.model.display(), failed.join("; ")),
        })
    }
}

fn print_wrote(cage: &Cage, path: &Path, say: &impl Fn(String)) {
    let m = &cage.metrics;
    say(format!(
        "wrote     {}: {} vertices, {} triangles; scaled distance max {:.4} mean {:.4}; volume ratio {}",
        path.display(),
        m.cage_vertices,
        m.cage_triangles,
        m.scaled_distance_max,
        m.scaled_distance_mean,
        m.volume_ratio.map_or("n/a (model not closed)".to_string(), |r| format!("{r:.3}"))
    ));
}

fn print_voxelize(cage: &Cage, say: &impl Fn(String)) {
    let (i, t) = (&cage.info, &cage.timings);
    say(format!(
        "voxelize  {} x {} x {} cells of {:.4}: {} feature, {} inner  ({:.3} s)",
        i.grid[0], i.grid[1], i.grid[2], i.voxel_size, i.feature_voxels, i.inner_voxels, t.voxelize
    ));
}

fn print_stages(cage: &Cage, say: &impl Fn(String)) {
    let (i, t, v) = (&cage.info, &cage.timings, &cage.verification);
    let guards = if i.guards_fired.is_empty() {
        "no guard fired".to_string()
    } else {
        let list: Vec<String> = i
            .guards_fired
            .iter()
            .map(|(g, n)| format!("{g:?} x{n}"))
            .collect();
        format!("guards fired: {}", list.join(", "))
    };
    say(format!(
        "tree      {} nodes, {} OBBs, {guards}  ({:.3} s)",
        i.tree_nodes, cage.metrics.obbs, t.tree
    ));
    let mr = &i.merge;
    say(format!(
        "merge     {} adjacent pairs, {} merges tried, {} kept, rejected: {} twisted, {} uncovered, {} overlap  ({:.3} s)",
        mr.adjacent_pairs, mr.tried, mr.kept, mr.rejected_twisted, mr.rejected_uncovered, mr.rejected_overlap, t.merge
    ));
    say(format!(
        "union     {} solid part(s), {} void(s) dropped, {} vertices{}  ({:.3} s)",
        i.solid_parts,
        i.voids_dropped,
        i.improve
            .as_ref()
            .map_or(cage.metrics.cage_vertices, |r| r.before.vertices),
        if i.repairs > 0 {
            format!(
                ", {} repair(s), {} merged solid(s) left",
                i.repairs, i.merged_solids
            )
        } else {
            String::new()
        },
        t.union
    ));
    if let Some(r) = &i.improve {
        say(format!(
            "improve   {} splits, {} collapses, {} flips, {} moves ({} refused by the guards); caps {} -> {}, needles {} -> {}, valence>{} {} -> {}, min angle {:.3} -> {:.3} deg, {} -> {} vertices  ({:.3} s)",
            r.splits, r.collapses, r.flips, r.moves,
            r.refused_splits + r.refused_collapses + r.refused_flips + r.refused_moves,
            r.before.caps, r.after.caps, r.before.needles, r.after.needles, 8,
            r.before.high_valence, r.after.high_valence, r.before.min_angle_deg, r.after.min_angle_deg,
            r.before.vertices, r.after.vertices, t.improve
        ));
    }
    let verdict = if v.passed() {
        "passed".to_string()
    } else {
        format!("FAILED: {}", v.failures().join(", "))
    };
    say(format!(
        "verify    {verdict} (closed {}, manifold {}, {} self-intersections, {} contacts, {:.2}% inside)  ({:.3} s)",
        v.closed,
        v.manifold,
        v.self_intersecting_pairs,
        v.cage_model_pairs,
        100.0 * v.inside_fraction,
        t.verify
    ));
}
