//! Prints two tables (release build, this machine):
//!
//! 1. for each model of the test catalogue, the cage figures and the median time of each stage
//!    over several runs;
//! 2. the mesh improvement's effect (paper 2.5): caps, needles, vertices of valence > 8 and the
//!    minimum angle, before and after.
//!
//! Our cages beside the paper's Table 1 are in `examples/table1.rs`.
//!
//! ```text
//! cargo run --release --example catalogue [-- --runs 5 --models DIR --only NAME --resolution 48]
//! ```
//!
//! Distances are the paper's scaled distances (cage vertex to model surface over the initial box
//! diagonal, Table 1). Loading the file is timed apart from the pipeline.

use obbcage::stages::voxel::VoxelSize;
use obbcage::{generate_cage, CageParams, Timings};
use std::time::Instant;

use obbcage_support::catalogue;
use obbcage_support::examples::{median, Options};

fn main() {
    let mut params = CageParams::default();
    let options = Options::parse(
        5,
        "--runs N, --models DIR, --only NAME, --resolution N",
        |flag, value| {
            let known = flag == "--resolution";
            if known {
                params.voxel.size = VoxelSize::Resolution(value.parse().expect("--resolution N"));
            }
            known
        },
    );
    let runs = options.runs;
    println!("median of {runs} runs per model; times in seconds; distances scaled by the initial box diagonal");
    println!(
        "{:<22} {:>6} {:>6} {:>5} {:>7} {:>7} {:>7} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6}",
        "model", "#V", "cageV", "OBBs", "d.min", "d.mean", "d.max", "vol", "load", "voxel", "tree", "merge", "union", "improve", "verify", "total", "ok"
    );
    let mut totals = Vec::new();
    let mut quality_rows = Vec::new();
    for name in catalogue::examples()
        .into_iter()
        .filter(|n| options.selected(n))
    {
        let t = Instant::now();
        let Some(model) = options.load(name) else {
            continue;
        };
        let load = t.elapsed().as_secs_f64();
        let mut timings: Vec<Timings> = Vec::new();
        let mut last = None;
        for _ in 0..runs {
            match generate_cage(&model, &params) {
                Ok(cage) => {
                    timings.push(cage.timings.clone());
                    last = Some(cage);
                }
                Err(e) => {
                    println!("{name:<22} failed: {e}");
                    break;
                }
            }
        }
        let Some(cage) = last else { continue };
        if let Some(r) = &cage.info.improve {
            quality_rows.push(format!(
                "{:<22} {:>5} -> {:<4} {:>5} -> {:<4} {:>5} -> {:<4} {:>7.3} -> {:<7.3} {:>5} -> {:<4} {:>4} {:>4}/{:<4}",
                name,
                r.before.caps,
                r.after.caps,
                r.before.needles,
                r.after.needles,
                r.before.high_valence,
                r.after.high_valence,
                r.before.min_angle_deg,
                r.after.min_angle_deg,
                r.before.vertices,
                r.after.vertices,
                cage.info.merged_solids,
                cage.info.merge.tried,
                cage.info.merge.adjacent_pairs,
            ));
        }
        let med = |f: fn(&Timings) -> f64| median(timings.iter().map(f).collect());
        let m = &cage.metrics;
        let total = med(|t| t.total);
        totals.push(total + load);
        println!(
            "{:<22} {:>6} {:>6} {:>5} {:>7.4} {:>7.4} {:>7.4} {:>6.2} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6}",
            name,
            m.model_vertices,
            m.cage_vertices,
            m.obbs,
            m.scaled_distance_min,
            m.scaled_distance_mean,
            m.scaled_distance_max,
            m.volume_ratio.unwrap_or(f64::NAN),
            load,
            med(|t| t.voxelize),
            med(|t| t.tree),
            med(|t| t.merge),
            med(|t| t.union),
            med(|t| t.improve),
            med(|t| t.verify),
            total,
            if cage.verification.passed() { "yes" } else { "NO" }
        );
    }
    if !totals.is_empty() {
        let worst = totals.iter().cloned().fold(0.0, f64::max);
        println!("slowest model end to end (load + median pipeline): {worst:.3} s");
    }
    println!();
    println!(
        "mesh improvement (paper 2.5), before -> after; merges in the cage / tried / adjacent pairs (2.4)"
    );
    println!(
        "{:<22} {:>13} {:>13} {:>13} {:>19} {:>13} {:>14}",
        "model", "caps", "needles", "valence>8", "min angle (deg)", "vertices", "merges"
    );
    for row in quality_rows {
        println!("{row}");
    }
}
