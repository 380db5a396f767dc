//! `obbcage`, the command-line tool: the only part of the project that prints, reads arguments
//! and sets exit codes.
//!
//! - [`args`]: the flags, and how they map onto [`CageParams`];
//! - [`outputs`]: where each file goes, checked before any work, and writing them;
//! - [`lines`]: the one line per stage printed for people;
//! - [`check`]: `obbcage check`, any cage judged as `generate` judges its own;
//! - [`batch`], [`child`], [`results`]: `obbcage batch`, many models, one process each;
//! - [`compare`]: `obbcage compare`, two batch runs model by model;
//! - [`deform`]: the `bind` and `deform` commands.

mod args;
mod batch;
mod check;
mod child;
mod compare;
mod deform;
mod lines;
mod outputs;
mod results;

use args::{params, parse_levels, refine_params, Cli, Command, GenerateArgs, MethodArg};
use clap::{CommandFactory, FromArgMatches};
use lines::{coarsened, holes, print_parts, print_stages, print_voxelize, print_wrote};
use obbcage::io;
use obbcage::preview;
use obbcage::report::{self, LevelEntry, LevelsReport, Report, VoxelReport};
use obbcage::stages::verify::Verification;
use obbcage::voxel_cage::voxel_cage;
use obbcage::{generate_cage, generate_levels, CageParams, Cancel, Error};
use outputs::{
    check_output, check_output_path, default_output, failed_name, keep_failed, level_path,
    write_cage, write_failure, Sources, Targets,
};
use std::path::Path;
use std::process::ExitCode;
use std::sync::OnceLock;
use std::time::Instant;

/// Exit code for bad input or parameters.
pub(crate) const EXIT_INPUT: u8 = 2;
/// Exit code for a cage that failed verification, or an internal failure.
pub(crate) const EXIT_FAILED: u8 = 1;
/// Exit code for a run stopped by Ctrl-C (SIGINT), as shells give a process it ends: 128 + 2.
pub(crate) const EXIT_INTERRUPTED: u8 = 130;

/// The token the first Ctrl-C (SIGINT) cancels: the run stops at its next check and writes
/// nothing. A second Ctrl-C ends the process at once, as without the handler.
static INTERRUPT: OnceLock<Cancel> = OnceLock::new();

extern "C" fn on_interrupt(_: libc::c_int) {
    // Only an atomic store and a signal call: both safe in a signal handler.
    if let Some(cancel) = INTERRUPT.get() {
        cancel.cancel();
    }
    // SAFETY: restoring the default disposition, allowed in a handler.
    unsafe { libc::signal(libc::SIGINT, libc::SIG_DFL) };
}

/// The run's cancel token, cancelled by Ctrl-C once [`catch_interrupt`] has been called.
pub(crate) fn interrupt() -> Cancel {
    INTERRUPT.get_or_init(Cancel::new).clone()
}

/// Makes the first Ctrl-C cancel the run instead of ending the process: `generate` only, whose
/// pipeline checks the token. Every other command ends at once on Ctrl-C, as before; its writes
/// are atomic, so nothing half-written is left.
fn catch_interrupt() {
    interrupt();
    // SAFETY: installing a handler that only stores to an atomic, before any thread starts.
    unsafe {
        libc::signal(
            libc::SIGINT,
            on_interrupt as extern "C" fn(libc::c_int) as libc::sighandler_t,
        )
    };
}

/// Exit 130 when Ctrl-C came after the pipeline's last check: nothing is written then either.
fn stop_if_interrupted(model: &Path) -> Result<(), Failure> {
    if interrupt().is_cancelled() {
        return Err(library_failure(model, Error::Cancelled));
    }
    Ok(())
}

/// A message and the exit code it goes with.
pub(crate) struct Failure {
    pub(crate) code: u8,
    pub(crate) message: String,
}

impl Failure {
    pub(crate) fn input(message: impl Into<String>) -> Failure {
        Failure {
            code: EXIT_INPUT,
            message: message.into(),
        }
    }
}

fn main() -> ExitCode {
    // Like other Unix tools, end quietly when the reader of standard output goes away
    // (`obbcage batch --summary DIR | head`), instead of panicking on the broken pipe.
    // SAFETY: setting a signal's disposition to the default, before any thread starts.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    let matches = Cli::command().get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    let result = match (&cli.command, matches.subcommand()) {
        (Command::Generate(args), Some((_, sub))) => {
            catch_interrupt();
            generate(args, sub)
        }
        (Command::Check(args), _) => check::check(args),
        (Command::Batch(args), Some((_, sub))) => batch::batch(args, sub),
        (Command::Compare(args), _) => compare::compare(args),
        (Command::Bind(args), _) => deform::bind(args),
        (Command::Deform(args), _) => deform::deform(args),
        (_, None) => Err(Failure::input("no subcommand; see obbcage --help")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("obbcage: error: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}

/// Reads a mesh and says how big it is; a file that cannot be read is bad input.
pub(crate) fn load(path: &Path, say: &impl Fn(String)) -> Result<obbcage::Mesh, Failure> {
    load_as(path, None, say)
}

/// [`load`], the line naming what the mesh is (`what`: "rest cage of", say).
pub(crate) fn load_as(
    path: &Path,
    what: Option<&str>,
    say: &impl Fn(String),
) -> Result<obbcage::Mesh, Failure> {
    let t = Instant::now();
    let mesh = io::read_mesh(path).map_err(|e| Failure::input(e.to_string()))?;
    say(format!(
        "load      {}: {}{} vertices, {} triangles  ({:.3} s)",
        path.display(),
        what.map_or(String::new(), |w| format!("{w} of ")),
        mesh.positions().len(),
        mesh.triangles().len(),
        t.elapsed().as_secs_f64()
    ));
    Ok(mesh)
}

pub(crate) fn library_failure(model: &Path, e: Error) -> Failure {
    if let Error::Cancelled = e {
        return Failure {
            code: EXIT_INTERRUPTED,
            message: format!("{}: interrupted; nothing was written", model.display()),
        };
    }
    Failure {
        code: if e.is_input_error() {
            EXIT_INPUT
        } else {
            EXIT_FAILED
        },
        message: format!("{}: {e}", model.display()),
    }
}

fn generate(args: &GenerateArgs, matches: &clap::ArgMatches) -> Result<(), Failure> {
    let mut params = params(&args.pipeline, matches)?;
    params.refine = refine_params(args, matches)?;
    if !params.refine.is_empty()
        && (args.levels.is_some() || args.pipeline.method == MethodArg::Voxel)
    {
        return Err(Failure::input(format!(
            "{}: --refine-obb and --refine-region refine the one tree of an OBB cage: drop --levels and --method voxel",
            args.model.display()
        )));
    }
    let given = |id: &str| matches.value_source(id) == Some(clap::parser::ValueSource::CommandLine);
    if args.pipeline.method == MethodArg::Voxel
        && (given("parts") || given("parts_gap") || given("parts_budget"))
    {
        return Err(Failure::input(format!(
            "{}: --method voxel makes the voxel cage of one grid over the whole model: drop --parts, --parts-gap and --parts-budget",
            args.model.display()
        )));
    }
    if args.pipeline.method == MethodArg::Voxel
        && (args.levels.is_some() || !args.obbs.is_empty() || args.preview.is_some())
    {
        return Err(Failure::input(format!(
            "{}: --method voxel makes one cage from the voxels, without boxes, levels or a preview: drop --obbs, --levels and --preview",
            args.model.display()
        )));
    }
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
    let preview_params =
        crate::args::preview_params(args.preview_width, args.preview_height, &args.preview_views);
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
        outputs::check_json_name(r)?;
        check_output(r, &args.model, "report", true)?;
    }
    let say = |line: String| {
        if !args.quiet && !args.json {
            eprintln!("{line}");
        }
    };

    let model = load(&args.model, &say)?;

    if args.pipeline.method == MethodArg::Voxel {
        return voxel_method(args, &model, &params, &targets[0], &say);
    }
    let sources = Sources {
        model: &model,
        preview: &preview_params,
    };
    match levels {
        None => generate_one(args, &sources, &params, &targets[0], &say),
        Some(levels) => generate_hierarchy(args, &sources, &params, &levels, &targets, &say),
    }
}

/// The voxel cage of the paper's Fig. 13 (`--method voxel`): written when verified, else exit 1
/// (and kept under a name that says so with `--keep-failed`).
fn voxel_method(
    args: &GenerateArgs,
    model: &obbcage::Mesh,
    params: &CageParams,
    targets: &Targets,
    say: &impl Fn(String),
) -> Result<(), Failure> {
    let t = Instant::now();
    let cage = voxel_cage(model, &params.voxel).map_err(|e| library_failure(&args.model, e))?;
    stop_if_interrupted(&args.model)?;
    let seconds = t.elapsed().as_secs_f64();
    let v = &cage.verification;
    let metrics = obbcage::stages::metrics::measure(
        &cage.mesh,
        model,
        0,
        &v.vertex_distances,
        cage.initial_box_diagonal,
        params.verify.hausdorff,
        &params.verify.gaps,
    );
    say(format!(
        "voxels    {} solid voxels of {:.4} in {} runs, united: {} vertices, {} triangles  ({seconds:.3} s)",
        cage.solid_voxels,
        cage.voxel_size,
        cage.runs,
        metrics.cage_vertices,
        metrics.cage_triangles
    ));
    let passed = v.passed();
    let input = args.model.display().to_string();
    let out_name = targets.cage.display().to_string();
    let report = |output| VoxelReport {
        input: &input,
        output,
        method: "voxel",
        passed,
        failures: v.failures(),
        voxel: &params.voxel,
        voxel_size: cage.voxel_size,
        solid_voxels: cage.solid_voxels,
        runs: cage.runs,
        metrics: &metrics,
        verification: v,
        seconds,
    };
    if !passed {
        let mut message = format!(
            "the voxel cage failed verification ({}); no cage was written",
            v.failures().join(", ")
        );
        if args.keep_failed {
            let path = failed_name(&targets.cage);
            io::write_mesh(&path, &cage.mesh).map_err(write_failure)?;
            message = format!(
                "{message} except the failed cage, kept as {}",
                path.display()
            );
        }
        emit_report(args, &report(None))?;
        return Err(Failure {
            code: EXIT_FAILED,
            message,
        });
    }
    io::write_mesh(&targets.cage, &cage.mesh).map_err(write_failure)?;
    emit_report(args, &report(Some(&out_name)))?;
    print_wrote(&metrics, &targets.cage, say);
    Ok(())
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
            print_stages(&cage, params, say);
            let mut message = format!(
                "the cage failed verification after {attempts} repair attempts ({}); no cage was written{}",
                failures.join(", "),
                clearance_hint(&cage.verification)
            );
            if args.keep_failed {
                let kept = keep_failed(&cage, targets, sources)?;
                message = format!("{message} except the failed cage, kept as {kept}");
            }
            // The report says why, for scripts: `passed` false, the failures, no output.
            emit_report(args, &Report::new(&cage, params, Some(&input), None))?;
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
    print_stages(&cage, params, say);
    stop_if_interrupted(&args.model)?;
    if let Some(missed) = budget_missed(&cage, args.strict_budget) {
        if args.strict_budget {
            emit_report(args, &Report::new(&cage, params, Some(&input), None))?;
            return Err(Failure {
                code: EXIT_FAILED,
                message: format!("{}: {missed}; no cage was written", args.model.display()),
            });
        }
    }
    write_cage(&cage, targets, sources, say)?;
    let out_name = targets.cage.display().to_string();
    emit_report(
        args,
        &Report::new(&cage, params, Some(&input), Some(&out_name)),
    )?;
    print_wrote(&cage.metrics, &targets.cage, say);
    Ok(())
}

/// The phrase for a cage over its vertex budget (`info.budget.missed`), printed as a warning
/// line unless `strict` makes it the error; `None` when the budget was met or there is none.
fn budget_missed(cage: &obbcage::Cage, strict: bool) -> Option<String> {
    let missed = cage.info.budget?.missed?;
    let phrase = format!(
        "the cage has {} vertices, over --max-vertices {}: the guarded collapses could go no further",
        missed.got, missed.requested
    );
    if !strict {
        eprintln!("obbcage: warning: {phrase} (the report's info.budget.missed; --strict-budget makes this an error)");
    }
    Some(phrase)
}

/// Writes `report` to `--report FILE.json` and prints it with `--json`.
fn emit_report(args: &GenerateArgs, report: &impl serde::Serialize) -> Result<(), Failure> {
    let text = report::to_json(report);
    if let Some(r) = &args.report {
        io::write_atomic(r, text.as_bytes()).map_err(write_failure)?;
    }
    if args.json {
        println!("{text}");
    }
    Ok(())
}

/// What to try when a cage failed only for coming nearer to the model than `--min-clearance`:
/// the improvement keeps its moves at the clearance, but the union's own vertices and the
/// clean-up's merges can lie nearer, and larger boxes move them out.
fn clearance_hint(v: &Verification) -> &'static str {
    if v.too_near() && v.failures().len() == 1 {
        " (a smaller --min-clearance, or larger boxes with --enlarge, may pass)"
    } else {
        ""
    }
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
    if run.cages.iter().any(|c| matches!(c, Err(Error::Cancelled))) {
        return Err(library_failure(&args.model, Error::Cancelled));
    }
    stop_if_interrupted(&args.model)?;
    let grids = run.voxelized.grids();
    let v = grids[0];
    if grids.len() > 1 {
        say(format!(
            "voxelize  {} grids, one per cluster of parts: {} feature, {} inner in all, shared by {} levels  ({:.3} s)",
            grids.len(),
            grids.iter().map(|g| g.feature_count).sum::<usize>(),
            grids.iter().map(|g| g.inner_count).sum::<usize>(),
            levels.len(),
            run.voxelized.seconds()
        ));
    } else {
        say(format!(
            "voxelize  {} x {} x {} cells of {:.4}{}: {} feature, {} inner{}, shared by {} levels  ({:.3} s)",
            v.dims[0],
            v.dims[1],
            v.dims[2],
            v.size,
            coarsened(v.coarsened_from),
            v.feature_count,
            v.inner_count,
            holes(&v.holes),
            levels.len(),
            run.voxelized.seconds()
        ));
    }
    let input = args.model.display().to_string();
    let names: Vec<String> = targets
        .iter()
        .map(|t| t.cage.display().to_string())
        .collect();
    let level_params: Vec<CageParams> = levels.iter().map(|&l| params.with_level(l)).collect();
    let mut entries = Vec::new();
    let mut failed = Vec::new();
    for (k, (result, &(eta, varsigma))) in run.cages.iter().zip(levels).enumerate() {
        say(format!(
            "level {k}   eta {eta}, varsigma {varsigma} -> {}",
            names[k]
        ));
        let mut entry = LevelEntry {
            level: k,
            eta,
            varsigma,
            error: None,
            report: None,
        };
        match result {
            Ok(cage) => {
                print_parts(cage, say);
                print_stages(cage, &level_params[k], say);
                if let Some(missed) = budget_missed(cage, args.strict_budget) {
                    if args.strict_budget {
                        let message = format!(
                            "level {k} (eta {eta}, varsigma {varsigma}): {missed}, not written"
                        );
                        entry.error = Some(message.clone());
                        entry.report =
                            Some(Report::new(cage, &level_params[k], Some(&input), None));
                        failed.push(message);
                        entries.push(entry);
                        continue;
                    }
                }
                write_cage(cage, &targets[k], sources, say)?;
                print_wrote(&cage.metrics, &targets[k].cage, say);
                entry.report = Some(Report::new(
                    cage,
                    &level_params[k],
                    Some(&input),
                    Some(&names[k]),
                ));
            }
            Err(Error::Unverified {
                attempts,
                failures,
                cage,
            }) => {
                print_parts(cage, say);
                print_stages(cage, &level_params[k], say);
                let mut message = format!(
                    "level {k} (eta {eta}, varsigma {varsigma}) failed verification after {attempts} repair attempts ({}), not written{}",
                    failures.join(", "),
                    clearance_hint(&cage.verification)
                );
                if args.keep_failed {
                    let kept = keep_failed(cage, &targets[k], sources)?;
                    message = format!("{message} but kept as {kept}");
                }
                entry.error = Some(message.clone());
                entry.report = Some(Report::new(cage, &level_params[k], Some(&input), None));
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
            input: Some(&input),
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
