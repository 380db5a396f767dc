//! Prints three tables (release build, this machine):
//!
//! 1. for each model of the test catalogue, the cage figures and the median time of each stage
//!    over several runs;
//! 2. the mesh improvement's effect (paper 2.5): caps, needles, vertices of valence > 8 and the
//!    minimum angle, before and after;
//! 3. our cages beside the paper's Table 1, on the models we have of it.
//!
//! ```text
//! cargo run --release --example catalogue [-- --runs 5 --models DIR --resolution 48]
//! ```
//!
//! Distances are the paper's scaled distances (cage vertex to model surface over the initial box
//! diagonal, Table 1). Loading the file is timed apart from the pipeline.

use obbcage::io::read_mesh;
use obbcage::voxel::VoxelSize;
use obbcage::{generate_cage, CageParams, Timings};
use std::path::PathBuf;
use std::time::Instant;

const MODELS: &[&str] = &[
    "homer.off",
    "horse.off",
    "fertility.off",
    "tsttorusmodel.off",
    "octopus.off",
    "cow.obj",
    "armadillo.obj",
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

fn main() {
    let mut runs = 5usize;
    let mut dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/models");
    let mut params = CageParams::default();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().unwrap_or_else(|| panic!("{a} needs a value"));
        match a.as_str() {
            "--runs" => runs = value().parse().expect("--runs N"),
            "--models" => dir = PathBuf::from(value()),
            "--resolution" => {
                params.voxel.size = VoxelSize::Resolution(value().parse().expect("--resolution N"))
            }
            other => panic!("unknown argument {other}; use --runs N, --models DIR, --resolution N"),
        }
    }
    println!("median of {runs} runs per model; times in seconds; distances scaled by the initial box diagonal");
    println!(
        "{:<22} {:>6} {:>6} {:>5} {:>7} {:>7} {:>7} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6}",
        "model", "#V", "cageV", "OBBs", "d.min", "d.mean", "d.max", "vol", "load", "voxel", "tree", "merge", "union", "improve", "verify", "total", "ok"
    );
    let mut totals = Vec::new();
    let mut quality_rows = Vec::new();
    for name in MODELS {
        let path = dir.join(name);
        let t = Instant::now();
        let model = match read_mesh(&path) {
            Ok(m) => m,
            Err(e) => {
                println!("{name:<22} cannot load: {e}");
                continue;
            }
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
    println!();
    paper_table(&dir, &params);
}

/// One row of the paper's Table 1. Its "Ave." and "Max" headings are swapped (in every row
/// "Ave." is larger), so `max` here is its middle column and `mean` its last.
struct PaperRow {
    paper_model: &'static str,
    file: &'static str,
    note: &'static str,
    vertices: usize,
    cage_vertices: usize,
    obbs: usize,
    max: f64,
    mean: f64,
    eta: f64,
    varsigma: f64,
}

const PAPER: &[PaperRow] = &[
    PaperRow {
        paper_model: "Homer",
        file: "homer.off",
        note: "same model",
        vertices: 5103,
        cage_vertices: 64,
        obbs: 12,
        max: 0.132,
        mean: 0.069,
        eta: 0.75,
        varsigma: 0.5,
    },
    PaperRow {
        paper_model: "Dino",
        file: "dino_decimated.off",
        note: "other resolution",
        vertices: 5903,
        cage_vertices: 74,
        obbs: 10,
        max: 0.058,
        mean: 0.028,
        eta: 0.75,
        varsigma: 0.5,
    },
    PaperRow {
        paper_model: "Shark",
        file: "shark_b_decimated.off",
        note: "other resolution, open",
        vertices: 4820,
        cage_vertices: 80,
        obbs: 13,
        max: 0.106,
        mean: 0.045,
        eta: 0.75,
        varsigma: 0.5,
    },
    PaperRow {
        paper_model: "Dancer",
        file: "dancer2_decimated.off",
        note: "other resolution",
        vertices: 2396,
        cage_vertices: 43,
        obbs: 8,
        max: 0.047,
        mean: 0.019,
        eta: 0.75,
        varsigma: 0.5,
    },
    PaperRow {
        paper_model: "Torus",
        file: "tsttorusmodel.off",
        note: "substitute torus",
        vertices: 5566,
        cage_vertices: 32,
        obbs: 8,
        max: 0.063,
        mean: 0.057,
        eta: 0.75,
        varsigma: 0.5,
    },
    PaperRow {
        paper_model: "Octopus",
        file: "octopus.off",
        note: "other resolution",
        vertices: 5059,
        cage_vertices: 204,
        obbs: 48,
        max: 0.120,
        mean: 0.043,
        eta: 0.75,
        varsigma: 0.5,
    },
    PaperRow {
        paper_model: "Horse 12(b)",
        file: "horse.off",
        note: "other resolution",
        vertices: 5560,
        cage_vertices: 53,
        obbs: 7,
        max: 0.144,
        mean: 0.070,
        eta: 0.75,
        varsigma: 0.3,
    },
    PaperRow {
        paper_model: "Horse 12(d)",
        file: "horse.off",
        note: "other resolution",
        vertices: 5560,
        cage_vertices: 111,
        obbs: 11,
        max: 0.140,
        mean: 0.053,
        eta: 0.8,
        varsigma: 0.6,
    },
    PaperRow {
        paper_model: "Woman",
        file: "polygirl.off",
        note: "substitute figure",
        vertices: 25172,
        cage_vertices: 78,
        obbs: 15,
        max: 0.130,
        mean: 0.059,
        eta: 0.75,
        varsigma: 0.5,
    },
];

fn paper_table(dir: &std::path::Path, params: &CageParams) {
    println!("beside the paper's Table 1 (paper: Xian, Lin, Gao 2012; max = its \"Ave.\" column, see DESIGN.md)");
    println!(
        "{:<12} {:<22} {:<24} {:>11} {:>11} {:>13} {:>15} {:>15} {:>8}",
        "paper model",
        "our file",
        "note",
        "#V ours/pap",
        "OBBs o/p",
        "cageV o/p",
        "d.max o/p",
        "d.mean o/p",
        "cageV±35%"
    );
    for row in PAPER {
        let mut p = params.clone();
        p.tree.eta = row.eta;
        p.tree.varsigma = row.varsigma;
        let result = read_mesh(&dir.join(row.file))
            .map_err(|e| e.to_string())
            .and_then(|m| {
                generate_cage(&m, &p)
                    .map(|c| (m.positions().len(), c))
                    .map_err(|e| e.to_string())
            });
        match result {
            Ok((v, cage)) => {
                let m = &cage.metrics;
                let off = (m.cage_vertices as f64 / row.cage_vertices as f64 - 1.0) * 100.0;
                println!(
                    "{:<12} {:<22} {:<24} {:>5}/{:<5} {:>5}/{:<5} {:>6}/{:<6} {:>7.3}/{:<7.3} {:>7.3}/{:<7.3} {:>+7.0}%",
                    row.paper_model, row.file, row.note, v, row.vertices, m.obbs, row.obbs, m.cage_vertices,
                    row.cage_vertices, m.scaled_distance_max, row.max, m.scaled_distance_mean, row.mean, off
                );
            }
            Err(e) => println!(
                "{:<12} {:<22} {:<24} no cage: {e}",
                row.paper_model, row.file, row.note
            ),
        }
    }
}
