//! Time and memory of each stage, and of the alpha wrap at the same vertex count (release
//! build, this machine).
//!
//! ```text
//! cargo run --release --example bench [-- --runs 5 --models DIR --only NAME --profile P]
//! ```
//!
//! `--profile paper` times the paper profile (`CageParams::paper()`) instead of ours.
//!
//! Per model: the median over the runs of each stage's time (`Timings`), of our end-to-end time
//! and of one alpha wrap at the alpha matched to our vertex count (search not timed), and the
//! ratio ours / wrap. Peak memory is the process's peak resident set (`VmHWM` of
//! /proc/self/status), reset (`5` written to /proc/self/clear_refs) before our runs and again
//! before the wrap's, so each figure is the peak of that side alone, including the loaded model
//! (the baseline after the reset is printed too). On a system without that file the peaks read 0.
//!
//! A second table runs the stages one by one, once (the first attempt of `generate_cage`, with
//! no repair), resetting the peak before each, and prints how far each stage's peak rose above
//! the memory resident when it began. Free heap pages are handed back to the system
//! (`malloc_trim`, glibc) before every reset, so a stage cannot hide its peak in pages freed
//! by the stage before.

use glam::DVec3;
use obbcage::mesh::Mesh;
use obbcage::stages::merge::{register_and_merge, Shape};
use obbcage::stages::{improve, tree, union, verify, voxel};
use obbcage::wrap::{alpha_wrap, wrap_to_vertex_count, MatchParams};
use obbcage::{generate_cage, CageParams, Error, Timings};
use std::time::Instant;

use obbcage_support::catalogue;
use obbcage_support::examples::{median, Options};

/// A field of /proc/self/status in MiB, 0 when unavailable.
fn status_mib(field: &str) -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with(field))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(0.0, |kib| kib / 1024.0)
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
extern "C" {
    /// glibc: hands free heap pages back to the system.
    fn malloc_trim(pad: usize) -> i32;
}

/// Resets the peak resident set to the current one; returns the current one (MiB).
fn reset_peak() -> f64 {
    // Without this, a stage reuses pages freed by the one before, still resident, and its
    // peak would not show.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only releases free memory; it is safe to call at any time.
    unsafe {
        malloc_trim(0);
    }
    // Writing "5" resets VmHWM (Linux >= 4.0); ignore failure, the peak then only grows.
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    status_mib("VmRSS:")
}

/// Runs `f` with the peak reset before it; returns its result and how far (MiB) the peak rose
/// above the memory resident at the start.
fn peak_of<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let start = reset_peak();
    let out = f();
    (out, status_mib("VmHWM:") - start)
}

/// The stages of `generate_cage`'s first attempt, one by one; the peak rise of each (MiB).
fn stage_peaks(model: &Mesh, params: &CageParams) -> Result<[f64; 6], String> {
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let (voxels, voxel_mib) = peak_of(|| voxel::voxelize(model, &params.voxel));
    let voxels = voxels.map_err(|x| e(&x))?;
    let vertices: Vec<DVec3> = model
        .positions()
        .iter()
        .map(|&p| DVec3::from_array(p))
        .collect();
    let (tree, tree_mib) = peak_of(|| tree::build_tree(&voxels, &vertices, &params.tree));
    let tree = tree.map_err(|x| e(&x))?;
    let ((solids, _), merge_mib) = peak_of(|| register_and_merge(&tree, &voxels, &params.merge));
    let shapes: Vec<Shape> = solids.iter().map(|s| s.shape.clone()).collect();
    let (shell, union_mib) = peak_of(|| union::union_solids(&shapes, 1));
    let shell = shell.map_err(|x| e(&x))?;
    let diagonal = voxels.initial_box.diagonal();
    let (improved, improve_mib) = peak_of(|| {
        improve::improve(
            &shell.mesh,
            &shell.vertex_corner_of,
            model,
            &params.improve,
            diagonal,
        )
    });
    let cage = improved.map_err(|x| e(&x))?.mesh;
    let (check, verify_mib) = peak_of(|| verify::verify(&cage, model));
    check.map_err(|x| e(&x))?;
    Ok([
        voxel_mib,
        tree_mib,
        merge_mib,
        union_mib,
        improve_mib,
        verify_mib,
    ])
}

fn main() {
    let mut params = CageParams::default();
    let options = Options::parse(
        5,
        "--runs N, --models DIR, --only NAME, --profile ours|paper",
        |flag, value| match (flag, value.as_str()) {
            ("--profile", "ours") => true,
            ("--profile", "paper") => {
                params = CageParams::paper();
                true
            }
            _ => false,
        },
    );
    let runs = options.runs;
    let mut stage_rows = Vec::new();
    println!(
        "{}median of {runs} runs, seconds; peak resident memory in MiB (base = after the reset)",
        match params.profile {
            obbcage::Profile::Ours => "",
            obbcage::Profile::Paper => "paper profile; ",
        }
    );
    println!(
        "{:<22} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>7} {:>6} {:>6} {:>5} {:>5} {:>7} {:>6} {:>7}",
        "model", "voxel", "tree", "merge", "union", "improv", "verify", "total", "cageV", "wrapV",
        "base", "peak", "wrap", "peak", "ours/wr"
    );
    for name in catalogue::examples()
        .into_iter()
        .filter(|n| options.selected(n))
    {
        let Some(model) = options.load(name) else {
            continue;
        };
        let base = reset_peak();
        let mut timings: Vec<Timings> = Vec::new();
        let mut totals = Vec::new();
        let mut cage_vertices = 0;
        for _ in 0..runs {
            let t = Instant::now();
            let result = generate_cage(&model, &params);
            totals.push(t.elapsed().as_secs_f64());
            let cage = match result {
                Ok(c) => c,
                Err(Error::Unverified { cage, .. }) => *cage,
                Err(e) => {
                    println!("{name:<22} no cage: {e}");
                    break;
                }
            };
            cage_vertices = cage.mesh.positions().len();
            timings.push(cage.timings);
        }
        if timings.len() < runs {
            continue;
        }
        let ours_peak = status_mib("VmHWM:");
        let matched = match wrap_to_vertex_count(&model, cage_vertices, &MatchParams::default()) {
            Ok(m) => m,
            Err(e) => {
                println!("{name:<22} no alpha wrap: {e}");
                continue;
            }
        };
        let wrap_vertices = matched.mesh.positions().len();
        let (alpha, offset) = (matched.alpha, matched.offset);
        drop(matched);
        reset_peak();
        let mut wrap_times = Vec::new();
        for _ in 0..runs {
            let t = Instant::now();
            let w = alpha_wrap(&model, alpha, offset).expect("wrapped before");
            wrap_times.push(t.elapsed().as_secs_f64());
            drop(w);
        }
        let wrap_peak = status_mib("VmHWM:");
        stage_rows.push(match stage_peaks(&model, &params) {
            Ok(p) => format!(
                "{name:<22} {:>6.1} {:>6.1} {:>6.1} {:>6.1} {:>6.1} {:>6.1}",
                p[0], p[1], p[2], p[3], p[4], p[5]
            ),
            Err(e) => format!("{name:<22} {e}"),
        });
        let med = |f: fn(&Timings) -> f64| median(timings.iter().map(f).collect());
        let (total, wrap) = (median(totals), median(wrap_times));
        println!(
            "{:<22} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>7.3} {:>6} {:>6} {:>5.0} {:>5.0} {:>7.3} {:>6.0} {:>7.1}",
            name,
            med(|t| t.voxelize),
            med(|t| t.tree),
            med(|t| t.merge),
            med(|t| t.union),
            med(|t| t.improve),
            med(|t| t.verify),
            total,
            cage_vertices,
            wrap_vertices,
            base,
            ours_peak,
            wrap,
            wrap_peak,
            total / wrap,
        );
    }
    println!();
    println!(
        "peak rise per stage above the memory resident when it began, MiB (one run, first attempt)"
    );
    println!(
        "{:<22} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6}",
        "model", "voxel", "tree", "merge", "union", "improv", "verify"
    );
    for row in stage_rows {
        println!("{row}");
    }
}
