//! Time and memory of each stage, and of the alpha wrap at the same vertex count (release
//! build, this machine).
//!
//! ```text
//! cargo run --release --example bench [-- --runs 5 --models DIR --only NAME]
//! ```
//!
//! Per model: the median over the runs of each stage's time (`Timings`), of our end-to-end time
//! and of one alpha wrap at the alpha matched to our vertex count (search not timed), and the
//! ratio ours / wrap. Peak memory is the process's peak resident set (`VmHWM` of
//! /proc/self/status), reset (`5` written to /proc/self/clear_refs) before our runs and again
//! before the wrap's, so each figure is the peak of that side alone, including the loaded model
//! (the baseline after the reset is printed too). On a system without that file the peaks read 0.

use obbcage::io::read_mesh;
use obbcage::wrap::{alpha_wrap, wrap_to_vertex_count, MatchParams};
use obbcage::{generate_cage, CageParams, Error, Timings};
use std::path::PathBuf;
use std::time::Instant;

const MODELS: &[&str] = &[
    "homer.off",
    "dino_decimated.off",
    "tsttorusmodel.off",
    "octopus.off",
    "horse.off",
    "armadillo.obj",
    "fertility.off",
    "cow.obj",
    "spot.obj",
    "elephant.obj",
    "bunny.off",
    "dancer2_decimated.off",
    "eight.off",
];

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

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

/// Resets the peak resident set to the current one; returns the current one (MiB).
fn reset_peak() -> f64 {
    // Writing "5" resets VmHWM (Linux >= 4.0); ignore failure, the peak then only grows.
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    status_mib("VmRSS:")
}

fn main() {
    let mut runs = 5usize;
    let mut dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/models");
    let mut only: Option<String> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().unwrap_or_else(|| panic!("{a} needs a value"));
        match a.as_str() {
            "--runs" => runs = value().parse().expect("--runs N"),
            "--models" => dir = PathBuf::from(value()),
            "--only" => only = Some(value()),
            other => panic!("unknown argument {other}; use --runs N, --models DIR, --only NAME"),
        }
    }
    let runs = runs.max(1);
    let params = CageParams::default();
    println!(
        "median of {runs} runs, seconds; peak resident memory in MiB (base = after the reset)"
    );
    println!(
        "{:<22} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>7} {:>6} {:>6} {:>5} {:>5} {:>7} {:>6} {:>7}",
        "model", "voxel", "tree", "merge", "union", "improv", "verify", "total", "cageV", "wrapV",
        "base", "peak", "wrap", "peak", "ours/wr"
    );
    for name in MODELS {
        if only.as_deref().is_some_and(|o| !name.starts_with(o)) {
            continue;
        }
        let model = match read_mesh(&dir.join(name)) {
            Ok(m) => m,
            Err(e) => {
                println!("{name:<22} cannot load: {e}");
                continue;
            }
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
}
