//! `obbcage check MODEL CAGE`: any cage, judged by the checks and figures of `generate`.

use crate::lines::{figures, print_verify};
use crate::outputs::{check_output, write_failure};
use crate::{library_failure, load, Failure, EXIT_FAILED};
use clap::Args;
use obbcage::check::check as check_cage;
use obbcage::report::{self, CheckReport};
use obbcage::stages::metrics::gaps::GapParams;
use obbcage::{io, Mesh, VerifyParams};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args)]
pub(crate) struct CheckArgs {
    /// The model the cage must hold: a triangle or polygon mesh (.obj, .off, .ply, .stl, .glb, .gltf).
    pub(crate) model: PathBuf,

    /// The cage to check: a closed triangle or polygon mesh (.obj, .off, .ply, .stl, .glb, .gltf).
    pub(crate) cage: PathBuf,

    /// Every cage vertex must be at least this far from the model, in model units [ours]
    #[arg(long, default_value_t = VerifyParams::default().min_clearance_model_units)]
    pub(crate) min_clearance: f64,

    /// Also measure the sampled two-sided Hausdorff distance (within 0.006 of the diagonal)
    #[arg(long)]
    pub(crate) hausdorff: bool,

    /// Bridged gaps: a gap point is at least this fraction of the model's bounding-box
    /// diagonal from the model (g) [ours]
    #[arg(long, default_value_t = GapParams::default().min_gap_of_diagonal)]
    pub(crate) gap_size: f64,

    /// Bridged gaps: the model lies within this fraction of the diagonal on two nearly
    /// opposite sides of a gap point (L) [ours]
    #[arg(long, default_value_t = GapParams::default().reach_of_diagonal)]
    pub(crate) gap_reach: f64,

    /// Write the JSON report (the keys of generate's report) to this file.
    #[arg(long, value_name = "FILE.json")]
    pub(crate) report: Option<PathBuf>,

    /// Print the JSON report on standard output instead of the lines.
    #[arg(long)]
    pub(crate) json: bool,

    /// Print nothing but errors.
    #[arg(short, long)]
    pub(crate) quiet: bool,
}

pub(crate) fn check(args: &CheckArgs) -> Result<(), Failure> {
    let start = Instant::now();
    let params = VerifyParams {
        min_clearance_model_units: args.min_clearance,
        hausdorff: args.hausdorff,
        gaps: GapParams {
            min_gap_of_diagonal: args.gap_size,
            reach_of_diagonal: args.gap_reach,
        },
    };
    params.validate().map_err(|e| {
        let flag = match e {
            obbcage::stages::verify::VerifyError::BadGaps(_) => "--gap-size/--gap-reach",
            _ => "--min-clearance",
        };
        Failure::input(format!("{flag}: {e}"))
    })?;
    if let Some(r) = &args.report {
        crate::outputs::check_json_name(r)?;
        check_output(r, &args.model, "report", true)?;
        check_output(r, &args.cage, "report", true)?;
    }
    let say = |line: String| {
        if !args.quiet && !args.json {
            eprintln!("{line}");
        }
    };
    let model = load(&args.model, &say)?;
    let cage = load(&args.cage, &say)?;
    if cage.is_point_cloud() {
        return Err(Failure::input(format!(
            "{}: the cage has no faces; a cage is a closed triangle or polygon surface",
            args.cage.display()
        )));
    }
    refuse_swapped(&args.model, &model, &args.cage, &cage, "check MODEL CAGE")?;
    let t = Instant::now();
    let checked =
        check_cage(&cage, &model, &params).map_err(|e| library_failure(&args.model, e))?;
    let v = &checked.verification;
    let verify_seconds = t.elapsed().as_secs_f64();
    print_verify(v, verify_seconds, &say);
    say(format!(
        "checked   {}: {}",
        args.cage.display(),
        figures(&checked.metrics)
    ));
    let (input, output) = (
        args.model.display().to_string(),
        args.cage.display().to_string(),
    );
    let report = CheckReport::new(
        &checked,
        &params,
        Some(&input),
        Some(&output),
        verify_seconds,
        start.elapsed().as_secs_f64(),
    );
    let text = report::to_json(&report);
    if let Some(r) = &args.report {
        io::write_atomic(r, text.as_bytes()).map_err(write_failure)?;
    }
    if args.json {
        println!("{text}");
    }
    if v.passed() {
        Ok(())
    } else {
        Err(Failure {
            code: EXIT_FAILED,
            message: format!(
                "{}: the cage fails ({})",
                args.cage.display(),
                v.failures().join(", ")
            ),
        })
    }
}

/// Refuses a "cage" within the bounding box of its "model" that has more vertices than the
/// model: a dense model and a coarse cage given the other way round (`usage` says the right
/// order). A cage that holds a model has the model's bounding box strictly inside its own; a
/// bad cage with fewer vertices is left to the check, which says how it fails.
pub(crate) fn refuse_swapped(
    model_path: &Path,
    model: &Mesh,
    cage_path: &Path,
    cage: &Mesh,
    usage: &str,
) -> Result<(), Failure> {
    if !within(model, cage) || cage.positions().len() <= model.positions().len() {
        return Ok(());
    }
    Err(Failure::input(format!(
        "{}: the cage lies within the bounding box of the model {} and has more vertices than \
         it, so it cannot hold it; the two look swapped (obbcage {usage})",
        cage_path.display(),
        model_path.display()
    )))
}

/// Whether the bounding box of `inner` lies within that of `outer` (touching included).
pub(crate) fn within(outer: &Mesh, inner: &Mesh) -> bool {
    let ([olo, ohi], [ilo, ihi]) = (outer.bounds(), inner.bounds());
    (0..3).all(|k| olo[k] <= ilo[k] && ihi[k] <= ohi[k])
}
