//! The paper's Table 1 (section 4) on our stand-ins for its models, with the paper's numbers
//! beside ours, for the improved slicing rule and for the original one (Fig. 9).
//!
//! ```text
//! cargo run --release --example table1 [-- --profile ours|paper --runs 3
//!                                            --rule both|improved|original --models DIR
//!                                            --short-edge X --motions 6 --no-budget]
//! ```
//!
//! `--profile paper` runs the paper's method (`CageParams::paper()`) instead of ours.
//!
//! Then the first rule's table again at the paper's cage vertex count (`--min-vertices` and
//! `--max-vertices` both set to it): our distances at the paper's cage size. Then Fig. 9 (the two rules side
//! by side) and Fig. 11 (Homer under random rigid motions).
//!
//! Each row runs the pipeline with the row's (eta, varsigma) and the default parameters
//! otherwise; the time is the median of `--runs` runs of the whole pipeline (loading apart).
//! A row whose model fails says why instead of giving figures.

use glam::{DMat3, DVec3};
use obbcage::io::read_mesh;
use obbcage::mesh::Mesh;
use obbcage::sample::surface_points;
use obbcage::stages::merge::Shape;
use obbcage::stages::tree::SplitRule;
use obbcage::stages::union::union_solids;
use obbcage::{generate_cage, Cage, CageParams, Profile};
use obbcage_support::paper::{PaperRow, TABLE_1};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use obbcage_support::examples::median;

/// The cage of one row and the median time, or why there is none.
fn run(
    model: &Mesh,
    row: &PaperRow,
    base: &CageParams,
    rule: SplitRule,
    runs: usize,
    budget: bool,
) -> Result<(Cage, f64), String> {
    let mut params = base.clone();
    params.tree.split_rule = rule;
    params.tree.eta = row.eta;
    params.tree.varsigma = row.varsigma;
    if budget {
        params.improve.max_vertices = Some(row.cage_vertices as u32);
        params.improve.min_vertices = Some(row.cage_vertices as u32);
    }
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..runs.max(1) {
        let cage = generate_cage(model, &params).map_err(|e| e.to_string())?;
        times.push(cage.timings.total);
        last = Some(cage);
    }
    Ok((last.expect("at least one run"), median(times)))
}

fn table(
    base: &CageParams,
    rule: SplitRule,
    models: &BTreeMap<String, Result<Mesh, String>>,
    runs: usize,
    budget: bool,
) -> Vec<Option<Cage>> {
    println!(
        "{} profile, {} slicing rule{}; ours / paper; distances scaled by the initial box diagonal; time: median of {runs}, ours on this machine, the paper's on a 2.6 GHz Core 2",
        match base.profile {
            Profile::Ours => "ours",
            Profile::Paper => "paper",
        },
        match rule {
            SplitRule::Improved => "improved (2.2)",
            SplitRule::Original => "original (Gottschalk et al. 1996, Fig. 9a)",
        },
        if budget {
            ", at the paper's cage V (--min-vertices and --max-vertices)"
        } else {
            ""
        }
    );
    println!(
        "{:<17} {:<22} {:>13} {:>11} {:>9} {:>15} {:>13} {:>13} {:>6} {:>14} {:>8}  note",
        "paper model",
        "our file",
        "#V",
        "cage V",
        "OBBs",
        "min",
        "mean",
        "max",
        "vol",
        "time (s)",
        "verified"
    );
    let mut cages = Vec::new();
    for row in TABLE_1 {
        let result = models[&row.key()]
            .as_ref()
            .map_err(|e| e.clone())
            .and_then(|m| run(m, row, base, rule, runs, budget).map(|c| (m.positions().len(), c)));
        match result {
            Ok((v, (cage, time))) => {
                let m = &cage.metrics;
                println!(
                    "{:<17} {:<22} {:>6}/{:<6} {:>5}/{:<5} {:>4}/{:<4} {:>7.4}/{:<7.4} {:>6.3}/{:<6.3} {:>6.3}/{:<6.3} {:>6} {:>6.2}/{:<7.1} {:>8}  {}",
                    row.model,
                    row.file,
                    v,
                    row.vertices,
                    m.cage_vertices,
                    row.cage_vertices,
                    m.obbs,
                    row.obbs,
                    m.scaled_distance_min,
                    row.min,
                    m.scaled_distance_mean,
                    row.mean,
                    m.scaled_distance_max,
                    row.max,
                    m.volume_ratio
                        .map_or("open".to_string(), |r| format!("{r:.2}")),
                    time,
                    row.seconds,
                    if cage.verification.passed() { "yes" } else { "NO" },
                    row.note
                );
                cages.push(Some(cage));
            }
            Err(e) => {
                println!("{:<17} {:<22} no cage: {e}", row.model, row.file);
                cages.push(None);
            }
        }
    }
    let met: Vec<&str> = TABLE_1
        .iter()
        .zip(&cages)
        .filter(|(row, cage)| cage.as_ref().is_some_and(|c| meets_aim(c, row)))
        .map(|(row, _)| row.model)
        .collect();
    println!(
        "aim (cage V within 35% of the paper's, max distance no larger): met on {} of {} rows{}{}",
        met.len(),
        TABLE_1.len(),
        if met.is_empty() { "" } else { ": " },
        met.join(", ")
    );
    println!();
    cages
}

/// The aim of the merging-and-improvement issue for one row: a cage vertex count within 35% of
/// the paper's, with a max distance no larger than the paper's.
fn meets_aim(cage: &Cage, row: &PaperRow) -> bool {
    let (ours, paper) = (cage.metrics.cage_vertices as f64, row.cage_vertices as f64);
    (ours - paper).abs() <= 0.35 * paper && cage.metrics.scaled_distance_max <= row.max
}

fn main() {
    let mut runs = 3usize;
    let mut motions = 6usize;
    let mut budget = true;
    let mut rules = vec![SplitRule::Improved, SplitRule::Original];
    let mut dir = obbcage_support::models();
    let mut base = CageParams::default();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().unwrap_or_else(|| panic!("{a} needs a value"));
        match a.as_str() {
            "--runs" => runs = value().parse().expect("--runs N"),
            "--profile" => {
                let short_edge = base.improve.short_edge_of_diagonal;
                base = match value().as_str() {
                    "ours" => CageParams::ours(),
                    "paper" => CageParams::paper(),
                    other => panic!("--profile {other}: use ours or paper"),
                };
                if short_edge != CageParams::ours().improve.short_edge_of_diagonal {
                    base.improve.short_edge_of_diagonal = short_edge;
                }
            }
            "--models" => dir = PathBuf::from(value()),
            "--short-edge" => base.improve.short_edge_of_diagonal = value().parse().expect("--short-edge X"),
            "--motions" => motions = value().parse().expect("--motions N"),
            "--no-budget" => budget = false,
            "--rule" => {
                rules = match value().as_str() {
                    "both" => vec![SplitRule::Improved, SplitRule::Original],
                    "improved" => vec![SplitRule::Improved],
                    "original" => vec![SplitRule::Original],
                    other => panic!("--rule {other}: use both, improved or original"),
                }
            }
            other => panic!(
                "unknown argument {other}; use --profile P, --runs N, --rule R, --models DIR, --short-edge X, --motions N, --no-budget"
            ),
        }
    }
    let models: BTreeMap<String, Result<Mesh, String>> =
        TABLE_1.iter().map(|r| (r.key(), load(&dir, r))).collect();
    let tables: Vec<(SplitRule, Vec<Option<Cage>>)> = rules
        .iter()
        .map(|&rule| (rule, table(&base, rule, &models, runs, false)))
        .collect();
    if budget {
        table(&base, rules[0], &models, runs, true);
    }
    if let [(_, improved), (_, original)] = &tables[..] {
        fig9(improved, original, &models);
    }
    println!();
    fig11(motions);
}

/// A small deterministic generator (xorshift64*), so the motions are the same on every run.
struct Random(u64);

impl Random {
    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let bits = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        lo + (hi - lo) * (bits as f64 / (1u64 << 53) as f64)
    }
}

/// Fig. 11 (3.4): Homer under random rotations and translations; the boxes and the cage should
/// stay the same and move with the model.
fn fig11(motions: usize) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/homer.off");
    let model = read_mesh(&path).expect("models/homer.off ships with the repository");
    let params = CageParams::default();
    let base = generate_cage(&model, &params).expect("homer gets a cage");
    let diagonal = base.info.initial_box_diagonal;
    println!("Fig. 11, Homer under {motions} random rigid motions (axis, angle, shift; seed 11)");
    println!(
        "{:<8} {:>6} {:>6} {:>6} {:>7} {:>14}",
        "motion", "OBBs", "cageV", "vol", "max", "centroid off"
    );
    let row = |name: &str, c: &Cage, off: f64| {
        let m = &c.metrics;
        println!(
            "{:<8} {:>6} {:>6} {:>6.3} {:>7.4} {:>14.5}",
            name,
            m.obbs,
            m.cage_vertices,
            m.volume_ratio.unwrap_or(f64::NAN),
            m.scaled_distance_max,
            off
        );
    };
    row("none", &base, 0.0);
    let mut random = Random(11);
    let (mut obbs, mut vol, mut off_max) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..motions {
        let axis = DVec3::new(
            random.uniform(-1.0, 1.0),
            random.uniform(-1.0, 1.0),
            random.uniform(-1.0, 1.0),
        )
        .normalize();
        let rotation = DMat3::from_axis_angle(axis, random.uniform(0.0, std::f64::consts::TAU));
        let shift = DVec3::new(
            random.uniform(-5.0, 5.0),
            random.uniform(-5.0, 5.0),
            random.uniform(-5.0, 5.0),
        );
        let positions = model
            .positions()
            .iter()
            .map(|&p| (rotation * DVec3::from_array(p) + shift).to_array())
            .collect();
        let moved = Mesh::new(positions, model.triangles().to_vec()).expect("same topology");
        match generate_cage(&moved, &params) {
            Ok(cage) => {
                let expected = rotation
                    * DVec3::from_array(base.mesh.volume_centroid().expect("closed"))
                    + shift;
                let off = DVec3::from_array(cage.mesh.volume_centroid().expect("closed"))
                    .distance(expected)
                    / diagonal;
                row(&format!("{k}"), &cage, off);
                let rel = |a: f64, b: f64| (a - b).abs() / b;
                obbs = obbs.max(rel(cage.metrics.obbs as f64, base.metrics.obbs as f64));
                vol = vol.max(rel(
                    cage.metrics.volume_ratio.unwrap_or(f64::NAN),
                    base.metrics.volume_ratio.unwrap_or(f64::NAN),
                ));
                off_max = off_max.max(off);
            }
            Err(e) => println!("{k:<8} no cage: {e}"),
        }
    }
    println!(
        "largest change against no motion: OBB count {:.0}%, volume ratio {:.1}%; centroid off by at most {off_max:.4} diagonals",
        100.0 * obbs,
        100.0 * vol
    );
}

/// The row's model: its file, or for a point-cloud row the points sampled from it.
fn load(dir: &Path, row: &PaperRow) -> Result<Mesh, String> {
    let mesh = read_mesh(&dir.join(row.file)).map_err(|e| e.to_string())?;
    match row.cloud_points {
        Some(n) => Mesh::new(surface_points(&mesh, n, 1), Vec::new()).map_err(|e| e.to_string()),
        None => Ok(mesh),
    }
}

/// Fig. 9: the two rules side by side, improved / original.
/// The volume of the union of the tree's leaf boxes (enlarged, before merging) over the
/// model's: how tight the boxes themselves are, before merging and improvement change them.
fn boxes_volume_ratio(cage: &Cage, model: &Mesh) -> Option<f64> {
    let boxes: Vec<Shape> = cage.tree.boxes.iter().map(|&b| Shape::Box(b)).collect();
    let model_volume = model.signed_volume();
    let shell = union_solids(&boxes, 1).ok()?;
    (cage.metrics.volume_ratio.is_some() && model_volume > 0.0)
        .then(|| shell.mesh.signed_volume() / model_volume)
}

fn fig9(
    improved: &[Option<Cage>],
    original: &[Option<Cage>],
    models: &BTreeMap<String, Result<Mesh, String>>,
) {
    println!("Fig. 9, improved / original rule, same parameters otherwise; boxes: the union of the leaf boxes before merging, over the model's volume");
    println!(
        "{:<17} {:>9} {:>13} {:>11} {:>13} {:>15}",
        "paper model", "OBBs", "boxes", "cage V", "vol", "max"
    );
    let (mut tighter, mut rows) = (0, 0);
    let (mut tighter_boxes, mut box_rows) = (0, 0);
    for ((row, a), b) in TABLE_1.iter().zip(improved).zip(original) {
        let (Some(a), Some(b)) = (a, b) else {
            println!("{:<17} (a rule gave no cage)", row.model);
            continue;
        };
        let (ma, mb) = (&a.metrics, &b.metrics);
        let vol = |m: &obbcage::stages::metrics::Metrics| {
            m.volume_ratio.map_or("open".into(), |r| format!("{r:.2}"))
        };
        let model = models[&row.key()].as_ref().ok();
        let (ba, bb) = match model {
            Some(m) => (boxes_volume_ratio(a, m), boxes_volume_ratio(b, m)),
            None => (None, None),
        };
        let show = |r: Option<f64>| r.map_or("open".into(), |r| format!("{r:.2}"));
        if let (Some(x), Some(y)) = (ba, bb) {
            box_rows += 1;
            tighter_boxes += usize::from(x < y);
        }
        println!(
            "{:<17} {:>4}/{:<4} {:>6}/{:<6} {:>5}/{:<5} {:>6}/{:<6} {:>7.3}/{:<7.3}",
            row.model,
            ma.obbs,
            mb.obbs,
            show(ba),
            show(bb),
            ma.cage_vertices,
            mb.cage_vertices,
            vol(ma),
            vol(mb),
            ma.scaled_distance_max,
            mb.scaled_distance_max
        );
        if let (Some(x), Some(y)) = (ma.volume_ratio, mb.volume_ratio) {
            rows += 1;
            tighter += usize::from(x < y);
        }
    }
    println!("the improved rule gives the tighter boxes (smaller union of leaf boxes) on {tighter_boxes} of {box_rows} closed models");
    println!("the improved rule gives the tighter cage (smaller volume ratio) on {tighter} of {rows} closed models");
}
