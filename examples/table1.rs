//! The paper's Table 1 (section 4) on our stand-ins for its models, with the paper's numbers
//! beside ours, for the improved slicing rule and for the original one (Fig. 9).
//!
//! ```text
//! cargo run --release --example table1 [-- --runs 3 --rule both|improved|original --models DIR]
//! ```
//!
//! Each row runs the pipeline with the row's (eta, varsigma) and the default parameters
//! otherwise; the time is the median of `--runs` runs of the whole pipeline (loading apart).
//! A row whose model fails says why instead of giving figures.

use obbcage::io::read_mesh;
use obbcage::mesh::Mesh;
use obbcage::paper::{PaperRow, TABLE_1};
use obbcage::tree::SplitRule;
use obbcage::{generate_cage, Cage, CageParams};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The cage of one row and the median time, or why there is none.
fn run(
    model: &Mesh,
    row: &PaperRow,
    base: &CageParams,
    rule: SplitRule,
    runs: usize,
) -> Result<(Cage, f64), String> {
    let mut params = base.clone();
    params.tree.split_rule = rule;
    params.tree.eta = row.eta;
    params.tree.varsigma = row.varsigma;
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
    models: &BTreeMap<&str, Result<Mesh, String>>,
    runs: usize,
) -> Vec<Option<Cage>> {
    println!(
        "{} slicing rule; ours / paper; distances scaled by the initial box diagonal; time: median of {runs}, ours on this machine, the paper's on a 2.6 GHz Core 2",
        match rule {
            SplitRule::Improved => "improved (2.2)",
            SplitRule::Original => "original (Gottschalk et al. 1996, Fig. 9a)",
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
        let result = models[row.file]
            .as_ref()
            .map_err(|e| e.clone())
            .and_then(|m| run(m, row, base, rule, runs).map(|c| (m.positions().len(), c)));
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
    println!();
    cages
}

fn main() {
    let mut runs = 3usize;
    let mut rules = vec![SplitRule::Improved, SplitRule::Original];
    let mut dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/models");
    let mut base = CageParams::default();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().unwrap_or_else(|| panic!("{a} needs a value"));
        match a.as_str() {
            "--runs" => runs = value().parse().expect("--runs N"),
            "--models" => dir = PathBuf::from(value()),
            "--short-edge" => base.improve.short_edge = value().parse().expect("--short-edge X"),
            "--rule" => {
                rules = match value().as_str() {
                    "both" => vec![SplitRule::Improved, SplitRule::Original],
                    "improved" => vec![SplitRule::Improved],
                    "original" => vec![SplitRule::Original],
                    other => panic!("--rule {other}: use both, improved or original"),
                }
            }
            other => panic!(
                "unknown argument {other}; use --runs N, --rule R, --models DIR, --short-edge X"
            ),
        }
    }
    let models: BTreeMap<&str, Result<Mesh, String>> = TABLE_1
        .iter()
        .map(|r| (r.file, load(&dir, r.file)))
        .collect();
    let tables: Vec<(SplitRule, Vec<Option<Cage>>)> = rules
        .iter()
        .map(|&rule| (rule, table(&base, rule, &models, runs)))
        .collect();
    if let [(_, improved), (_, original)] = &tables[..] {
        fig9(improved, original);
    }
}

fn load(dir: &Path, file: &str) -> Result<Mesh, String> {
    read_mesh(&dir.join(file)).map_err(|e| e.to_string())
}

/// Fig. 9: the two rules side by side, improved / original.
fn fig9(improved: &[Option<Cage>], original: &[Option<Cage>]) {
    println!("Fig. 9, improved / original rule, same parameters otherwise");
    println!(
        "{:<17} {:>9} {:>11} {:>13} {:>15}",
        "paper model", "OBBs", "cage V", "vol", "max"
    );
    let (mut tighter, mut rows) = (0, 0);
    for ((row, a), b) in TABLE_1.iter().zip(improved).zip(original) {
        let (Some(a), Some(b)) = (a, b) else {
            println!("{:<17} (a rule gave no cage)", row.model);
            continue;
        };
        let (ma, mb) = (&a.metrics, &b.metrics);
        let vol = |m: &obbcage::metrics::Metrics| {
            m.volume_ratio.map_or("open".into(), |r| format!("{r:.2}"))
        };
        println!(
            "{:<17} {:>4}/{:<4} {:>5}/{:<5} {:>6}/{:<6} {:>7.3}/{:<7.3}",
            row.model,
            ma.obbs,
            mb.obbs,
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
    println!("the improved rule gives the tighter cage (smaller volume ratio) on {tighter} of {rows} closed models");
}
