//! Throughput of `obbcage batch`: a whole folder with `--jobs 2` beside the sum of its single
//! runs (`obbcage generate` on each model alone, one after the other), in the same benchmark,
//! alternating, with medians over the runs. `--jobs 1` shows what the batch itself costs.
//!
//! ```text
//! cargo build --release && cargo run --release --example batch_bench [-- --runs 3 --models DIR]
//! ```
//!
//! The folder is searched as `batch` searches it (every .obj, .off, .ply and .stl file, bad
//! ones included). Its default is the repository's `models/`; the figure in
//! docs/batch-and-check.md is for the shared catalogue of 36 mesh files.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use obbcage_support::examples::{median, Options};

/// The `obbcage` binary beside this example's folder (target/release/examples/..).
fn binary() -> PathBuf {
    let exe = std::env::current_exe().expect("the example has a path");
    let bin = exe
        .parent()
        .and_then(Path::parent)
        .map(|d| d.join("obbcage"))
        .expect("target/<profile>/examples/");
    assert!(
        bin.exists(),
        "{} is missing: run cargo build --release first",
        bin.display()
    );
    bin
}

/// Runs `command` silently and returns its wall-clock seconds.
fn timed(command: &mut Command) -> f64 {
    let t = Instant::now();
    command
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .expect("the binary runs");
    t.elapsed().as_secs_f64()
}

/// One batch of `dir` into a fresh folder with `jobs` jobs: its seconds and the inputs it ran.
fn batch(bin: &Path, dir: &Path, scratch: &Path, jobs: usize) -> (f64, Vec<String>) {
    let out = scratch.join(format!("batch-{jobs}"));
    let _ = std::fs::remove_dir_all(&out);
    let seconds = timed(
        Command::new(bin)
            .arg("batch")
            .arg(dir)
            .arg("--out-dir")
            .arg(&out)
            .args(["--jobs", &jobs.to_string()]),
    );
    let record = std::fs::read_to_string(out.join("results.jsonl")).expect("a record");
    let inputs = record
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).expect("a JSON line");
            v["input"].as_str().expect("an input").to_string()
        })
        .collect();
    (seconds, inputs)
}

fn main() {
    let options = Options::parse(3, "--runs N --models DIR", |_, _| false);
    let bin = binary();
    let scratch = std::env::temp_dir().join(format!("obbcage-batch-bench-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).expect("a scratch folder");
    let (mut singles, mut one, mut two) = (Vec::new(), Vec::new(), Vec::new());
    let mut count = 0;
    for _ in 0..options.runs {
        let (t2, inputs) = batch(&bin, &options.dir, &scratch, 2);
        two.push(t2);
        count = inputs.len();
        let cage = scratch.join("single.cage.obj");
        singles.push(
            inputs
                .iter()
                .map(|m| {
                    timed(
                        Command::new(&bin)
                            .arg("generate")
                            .arg(m)
                            .arg("-o")
                            .arg(&cage),
                    )
                })
                .sum::<f64>(),
        );
        one.push(batch(&bin, &options.dir, &scratch, 1).0);
    }
    let _ = std::fs::remove_dir_all(&scratch);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (s, b1, b2) = (median(singles), median(one), median(two));
    println!(
        "{count} inputs of {}, {} runs, {cores} cores; medians of wall-clock seconds\n",
        options.dir.display(),
        options.runs
    );
    println!("| run | seconds | speed-up over the single runs |");
    println!("|---|---|---|");
    println!("| sum of single `generate` runs | {s:.2} | 1.00 |");
    println!("| `batch --jobs 1` | {b1:.2} | {:.2} |", s / b1);
    println!("| `batch --jobs 2` | {b2:.2} | {:.2} |", s / b2);
}
