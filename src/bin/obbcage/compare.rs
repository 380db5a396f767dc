//! `obbcage compare A B`: two batch runs (their `results.jsonl`) side by side, model by model:
//! the status, whether the cage was verified, its vertex count, volume ratio, smallest angle and
//! the time. A table for people, a JSON summary for scripts, and exit code 1 when B lost a
//! verified cage that A had, so that a variant can be checked against the baseline in CI.

use crate::results::{shorten, Line, Status, RESULTS};
use crate::{Failure, EXIT_FAILED};
use clap::Args;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub(crate) struct CompareArgs {
    /// The first batch run: its results.jsonl, or the folder holding it (the baseline)
    #[arg(value_name = "A")]
    pub(crate) a: PathBuf,

    /// The second batch run, compared with A: its results.jsonl, or the folder holding it
    #[arg(value_name = "B")]
    pub(crate) b: PathBuf,

    /// Write the JSON summary to this file; "-" prints it on standard output instead of the
    /// table
    #[arg(long, value_name = "FILE")]
    pub(crate) json: Option<PathBuf>,
}

/// What one run says of one model.
#[derive(Debug, Clone)]
struct Run {
    status: Status,
    verified: bool,
    vertices: Option<f64>,
    volume_ratio: Option<f64>,
    min_angle: Option<f64>,
    seconds: f64,
}

/// The medians over the models verified in both runs of B's figure over A's.
#[derive(Debug, Serialize)]
struct Ratios {
    vertices: Option<f64>,
    volume_ratio: Option<f64>,
    min_angle: Option<f64>,
    seconds: Option<f64>,
}

/// The JSON summary (`--json`).
#[derive(Debug, Serialize)]
struct Summary {
    a: String,
    b: String,
    /// Models in either run.
    models: usize,
    only_a: usize,
    only_b: usize,
    /// Models with a verified cage in both runs.
    both_ok: usize,
    /// Models with a verified cage in A and none in B (both ran them).
    lost: usize,
    /// Models with a verified cage in B and none in A (both ran them).
    gained: usize,
    lost_models: Vec<String>,
    gained_models: Vec<String>,
    /// Medians of B / A over the models verified in both.
    median_b_over_a: Ratios,
}

pub(crate) fn compare(args: &CompareArgs) -> Result<(), Failure> {
    let a = read(&args.a)?;
    let b = read(&args.b)?;
    let names: Vec<&String> = {
        let mut all: Vec<&String> = a.keys().chain(b.keys()).collect();
        all.sort();
        all.dedup();
        all
    };
    let mut table = String::from(
        "model                                     A           B           change  vertices A -> B      volume ratio A -> B       min angle A -> B        seconds A -> B\n",
    );
    let (mut lost, mut gained) = (Vec::new(), Vec::new());
    let (mut only_a, mut only_b, mut both_ok) = (0, 0, 0);
    let mut ratios: [Vec<f64>; 4] = Default::default();
    for name in &names {
        let (ra, rb) = (a.get(*name), b.get(*name));
        let change = match (ra, rb) {
            (Some(_), None) => {
                only_a += 1;
                "only A"
            }
            (None, Some(_)) => {
                only_b += 1;
                "only B"
            }
            (Some(x), Some(y)) => match (x.verified, y.verified) {
                (true, false) => {
                    lost.push((*name).clone());
                    "LOST"
                }
                (false, true) => {
                    gained.push((*name).clone());
                    "gained"
                }
                (true, true) => {
                    both_ok += 1;
                    let pairs = [
                        (x.vertices, y.vertices),
                        (x.volume_ratio, y.volume_ratio),
                        (x.min_angle, y.min_angle),
                        (Some(x.seconds), Some(y.seconds)),
                    ];
                    for (list, pair) in ratios.iter_mut().zip(pairs) {
                        if let (Some(p), Some(q)) = pair {
                            if p > 0.0 {
                                list.push(q / p);
                            }
                        }
                    }
                    ""
                }
                (false, false) => "",
            },
            (None, None) => unreachable!("every name is in one run"),
        };
        let status = |r: Option<&Run>| {
            r.map_or("-".to_string(), |r| {
                format!("{}{}", r.status.name(), if r.verified { "" } else { "*" })
            })
        };
        let field = |f: fn(&Run) -> Option<f64>| (ra.and_then(f), rb.and_then(f));
        table.push_str(&format!(
            "{:<41} {:<11} {:<11} {:<7} {:<20} {:<25} {:<23} {}\n",
            shorten(name, 41),
            status(ra),
            status(rb),
            change,
            difference(field(|r| r.vertices), 0, Change::Plus),
            difference(field(|r| r.volume_ratio), 3, Change::Times),
            difference(field(|r| r.min_angle), 1, Change::Plus),
            difference(field(|r| Some(r.seconds)), 2, Change::Times),
        ));
    }
    let [vertices, volume_ratio, min_angle, seconds] = ratios.map(median);
    let summary = Summary {
        a: args.a.display().to_string(),
        b: args.b.display().to_string(),
        models: names.len(),
        only_a,
        only_b,
        both_ok,
        lost: lost.len(),
        gained: gained.len(),
        lost_models: lost,
        gained_models: gained,
        median_b_over_a: Ratios {
            vertices,
            volume_ratio,
            min_angle,
            seconds,
        },
    };
    let json = serde_json::to_string_pretty(&summary).expect("plain data serializes");
    match args.json.as_deref() {
        Some(p) if p == Path::new("-") => println!("{json}"),
        other => {
            print!("{table}");
            let ratio = |r: Option<f64>| r.map_or("-".to_string(), |r| format!("x{r:.3}"));
            println!(
                "\n{} models: {} verified in both, {} lost, {} gained, {} only in A, {} only in B \
                 (a status with * has no verified cage)\nmedians of B / A over the {}: vertices {}, volume ratio {}, min angle {}, seconds {}",
                summary.models,
                summary.both_ok,
                summary.lost,
                summary.gained,
                summary.only_a,
                summary.only_b,
                summary.both_ok,
                ratio(summary.median_b_over_a.vertices),
                ratio(summary.median_b_over_a.volume_ratio),
                ratio(summary.median_b_over_a.min_angle),
                ratio(summary.median_b_over_a.seconds),
            );
            if let Some(path) = other {
                std::fs::write(path, format!("{json}\n")).map_err(|e| {
                    Failure::input(format!("{}: cannot write: {e}", path.display()))
                })?;
            }
        }
    }
    if summary.lost > 0 {
        return Err(Failure {
            code: EXIT_FAILED,
            message: format!(
                "B lost the verified cage of {} model(s) that A had: {}",
                summary.lost,
                summary.lost_models.join(", ")
            ),
        });
    }
    Ok(())
}

/// How a change is written: a difference (`+2`) or a ratio (`x1.05`).
#[derive(Clone, Copy)]
enum Change {
    Plus,
    Times,
}

/// "A -> B (change)", a figure of one run alone, or "-".
fn difference((a, b): (Option<f64>, Option<f64>), decimals: usize, change: Change) -> String {
    let show = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.decimals$}"));
    match (a, b) {
        (None, None) => "-".into(),
        (Some(x), Some(y)) => {
            let delta = match change {
                Change::Plus if format!("{x:.decimals$}") == format!("{y:.decimals$}") => {
                    "=".to_string()
                }
                Change::Plus => format!("{:+.decimals$}", y - x),
                Change::Times if x > 0.0 => format!("x{:.3}", y / x),
                Change::Times => "-".into(),
            };
            format!("{} -> {} ({delta})", show(a), show(b))
        }
        _ => format!("{} -> {}", show(a), show(b)),
    }
}

/// The median (the mean of the two middle values for an even count); `None` for no values.
fn median(mut values: Vec<f64>) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(values[n / 2]),
        _ => Some((values[n / 2 - 1] + values[n / 2]) / 2.0),
    }
}

/// The last line of each input in a batch's record (`path` is the file or its folder); every
/// line must be a record: one that is not is named by file and line number (exit code 2).
fn read(path: &Path) -> Result<BTreeMap<String, Run>, Failure> {
    let file = if path.is_dir() {
        path.join(RESULTS)
    } else {
        path.to_path_buf()
    };
    let text = std::fs::read_to_string(&file)
        .map_err(|e| Failure::input(format!("{}: {e}", file.display())))?;
    let mut runs = BTreeMap::new();
    for (k, text) in text.lines().enumerate() {
        if text.trim().is_empty() {
            continue;
        }
        let line: Line = serde_json::from_str(text).map_err(|e| {
            Failure::input(format!(
                "{}:{}: not a record of obbcage batch: {e}",
                file.display(),
                k + 1
            ))
        })?;
        let run = run(&line, file.parent().unwrap_or(Path::new(".")));
        runs.insert(line.input, run);
    }
    Ok(runs)
}

/// One record's figures: the metrics it holds, and the smallest angle from its report
/// (`info.improve.after.min_angle_deg`), found where the record says or beside the record.
fn run(line: &Line, dir: &Path) -> Run {
    let metric = |key: &str| {
        line.metrics
            .as_ref()
            .and_then(|m| m.get(key))
            .and_then(|v| v.as_f64())
    };
    let report = line.report.as_deref().and_then(|r| {
        let r = Path::new(r);
        let beside = r.file_name().map(|name| dir.join(name));
        [Some(r.to_path_buf()), beside]
            .into_iter()
            .flatten()
            .find_map(|p| std::fs::read(p).ok())
            .and_then(|bytes| serde_json::from_slice::<serde_json::Value>(&bytes).ok())
    });
    let passed = report
        .as_ref()
        .and_then(|r| r.get("passed"))
        .and_then(|p| p.as_bool());
    let min_angle = report.as_ref().and_then(|r| {
        r.pointer("/info/improve/after/min_angle_deg")
            .and_then(|a| a.as_f64())
    });
    Run {
        status: line.status,
        // A batch keeps a cage only when it passed verification; a report that says otherwise
        // wins.
        verified: line.status == Status::Ok && passed != Some(false),
        vertices: metric("cage_vertices"),
        volume_ratio: metric("volume_ratio"),
        min_angle,
        seconds: line.seconds,
    }
}
