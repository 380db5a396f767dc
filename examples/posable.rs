//! Posable cages (issue 34): per model, the bridged gaps, the volume ratio, the smallest angle,
//! the genus and the time of this build's `obbcage generate` against a baseline binary (the
//! release before), in the same run.
//!
//! ```text
//! cargo build --release && cargo run --release --example posable -- \
//!     --baseline PATH [--binary PATH] [--runs 3] [--only NAME] [--models DIR] [--fixed DIR]
//! ```
//!
//! The rows: every model of the examples' list at the defaults, then the armadillo and the horse
//! (from `--fixed DIR`, default the models folder) at 110 and 51 vertices, the counts of an
//! artist's cage (`--min-vertices N --max-vertices N`). Every run is a child process, the two
//! binaries taking turns run by run; `s` is the median wall time of a whole process (reading,
//! every stage, writing). Both cages of a row are measured by this build's figure
//! (`obbcage::stages::metrics::gaps`, the defaults g = 0.015, L = 0.08), so a baseline without
//! it is measured the same way; the volume ratio, the angle and the genus are the reports'.
//! `ok` says both cages passed verification. `--binary` defaults to the `obbcage` next to this
//! example (`target/release/obbcage`: build it first). `--points DIR` also writes, per row,
//! the gap points as small tetrahedra (`ROW.gaps.obj`) and those inside this build's cage
//! (`ROW.bridged.obj`) with the cage (`ROW.cage.obj`), to look at.

use obbcage::io::{read_mesh, write_mesh};
use obbcage::mesh::Mesh;
use obbcage::stages::metrics::gaps::{gap_points, GapParams, GapPoints};
use obbcage_support::catalogue;
use obbcage_support::examples::{median, Options};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// What one binary made of one model: the figures of its last run, and its wall times.
struct Outcome {
    passed: bool,
    bridged: Option<f64>,
    ratio: Option<f64>,
    angle: f64,
    genus: u64,
    seconds: Vec<f64>,
}

/// One child run of `binary` on `model` with `extra` flags; the cage and the report go to
/// `out` (the stem names the binary and the row). The report's figures, or why there are none.
fn run_once(
    binary: &Path,
    model: &Path,
    extra: &[String],
    out: &Path,
) -> Result<(serde_json::Value, f64), String> {
    let cage = PathBuf::from(format!("{}.obj", out.display()));
    let report = PathBuf::from(format!("{}.json", out.display()));
    let _ = std::fs::remove_file(&cage);
    let _ = std::fs::remove_file(&report);
    let t = Instant::now();
    let status = Command::new(binary)
        .arg("generate")
        .arg(model)
        .arg("-o")
        .arg(&cage)
        .arg("--report")
        .arg(&report)
        .arg("--quiet")
        .args(extra)
        .status()
        .map_err(|e| format!("{}: {e}", binary.display()))?;
    let seconds = t.elapsed().as_secs_f64();
    let text =
        std::fs::read_to_string(&report).map_err(|e| format!("exit {status}, no report: {e}"))?;
    let json = serde_json::from_str(&text).map_err(|e| format!("report: {e}"))?;
    Ok((json, seconds))
}

/// `runs` runs of each binary on one row, taking turns; the figures of each binary's last run.
fn row(
    binaries: &[(&str, PathBuf)],
    model: &Path,
    extra: &[String],
    runs: usize,
    scratch: &Path,
    label: &str,
    points: Option<&Path>,
) -> Vec<Result<Outcome, String>> {
    let mut seconds = vec![Vec::new(); binaries.len()];
    let mut last = vec![Err("no run".to_string()); binaries.len()];
    for _ in 0..runs {
        for (k, (name, binary)) in binaries.iter().enumerate() {
            let out = scratch.join(format!("{label}.{name}"));
            let r = run_once(binary, model, extra, &out);
            if let Ok((_, s)) = &r {
                seconds[k].push(*s);
            }
            last[k] = r.map(|(json, _)| json);
        }
    }
    let model_mesh = read_mesh(model);
    let gaps = model_mesh
        .as_ref()
        .map(|m| gap_points(m, &GapParams::default(), 2));
    binaries
        .iter()
        .zip(last)
        .zip(seconds)
        .map(|(((name, _), report), seconds)| {
            let report = report?;
            let gaps = gaps.as_ref().map_err(|e| e.to_string())?;
            let cage = read_mesh(&scratch.join(format!("{label}.{name}.obj")))
                .map_err(|e| format!("cage: {e}"))?;
            if let (Some(dir), true, Ok(mesh)) = (points, *name == "ours", &model_mesh) {
                write_points(dir, label, mesh, gaps, &cage);
            }
            let m = &report["metrics"];
            Ok(Outcome {
                passed: report["passed"].as_bool() == Some(true),
                bridged: gaps.bridged(&cage),
                ratio: m["volume_ratio"].as_f64(),
                angle: report["info"]["improve"]["after"]["min_angle_deg"]
                    .as_f64()
                    .unwrap_or(f64::NAN),
                genus: m["cage_genus"].as_u64().unwrap_or(0),
                seconds,
            })
        })
        .collect()
}

/// `points` as tetrahedra of size `size`, one mesh.
fn tetrahedra(points: &[[f64; 3]], size: f64) -> Option<Mesh> {
    let corners = [
        [1.0, 1.0, 1.0],
        [1.0, -1.0, -1.0],
        [-1.0, 1.0, -1.0],
        [-1.0, -1.0, 1.0],
    ];
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for p in points {
        let n = positions.len() as u32;
        positions.extend(corners.map(|c| [0, 1, 2].map(|k| p[k] + size * c[k])));
        triangles.extend([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]].map(|t| t.map(|i| n + i)));
    }
    Mesh::new(positions, triangles).ok()
}

/// Writes the gap points of `model` and those inside `cage` under `dir`, named by `label`.
fn write_points(dir: &Path, label: &str, model: &Mesh, gaps: &GapPoints, cage: &Mesh) {
    let [lo, hi] = model.bounds();
    let size = 0.003 * (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
    let inside = gaps.inside(cage);
    let bridged: Vec<[f64; 3]> = gaps
        .points
        .iter()
        .zip(&inside)
        .filter(|(_, &i)| i)
        .map(|(p, _)| *p)
        .collect();
    for (name, points) in [("gaps", &gaps.points), ("bridged", &bridged)] {
        if let Some(mesh) = tetrahedra(points, size) {
            let path = dir.join(format!("{label}.{name}.obj"));
            write_mesh(&path, &mesh).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        }
    }
    let path = dir.join(format!("{label}.cage.obj"));
    write_mesh(&path, cage).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
}

fn figure(x: Option<f64>) -> String {
    x.map_or("-".to_string(), |v| format!("{v:.3}"))
}

fn main() {
    let usage =
        "--baseline PATH, --binary PATH, --runs N, --only NAME, --models DIR, --fixed DIR, --points DIR";
    let mut baseline: Option<PathBuf> = None;
    let mut binary: Option<PathBuf> = None;
    let mut fixed: Option<PathBuf> = None;
    let mut points: Option<PathBuf> = None;
    let options = Options::parse(3, usage, |flag, value| {
        match flag {
            "--baseline" => baseline = Some(value.into()),
            "--binary" => binary = Some(value.into()),
            "--fixed" => fixed = Some(value.into()),
            "--points" => points = Some(value.into()),
            _ => return false,
        }
        true
    });
    let binary = binary.unwrap_or_else(|| {
        let exe = std::env::current_exe().expect("the example's path");
        exe.parent()
            .and_then(Path::parent)
            .expect("target/release/examples")
            .join("obbcage")
    });
    let mut binaries = vec![("ours", binary)];
    if let Some(b) = baseline {
        binaries.insert(0, ("baseline", b));
    }
    let scratch = std::env::temp_dir().join(format!("obbcage-posable-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).expect("a scratch folder");
    let fixed = fixed.unwrap_or_else(|| options.dir.clone());
    if let Some(dir) = &points {
        std::fs::create_dir_all(dir).expect("the --points folder");
    }

    let mut rows: Vec<(String, PathBuf, Vec<String>)> = catalogue::examples()
        .into_iter()
        .map(|file| (file.to_string(), options.dir.join(file), Vec::new()))
        .collect();
    for (file, count) in [
        ("armadillo.obj", 110),
        ("armadillo.obj", 51),
        ("horse.off", 110),
        ("horse.off", 51),
    ] {
        let n = count.to_string();
        let flags = vec![
            "--min-vertices".into(),
            n.clone(),
            "--max-vertices".into(),
            n,
        ];
        rows.push((format!("{file} @{count}"), fixed.join(file), flags));
    }

    let names: Vec<&str> = binaries.iter().map(|b| b.0).collect();
    println!(
        "runs {} per binary; columns per binary in the order {}",
        options.runs,
        names.join(", ")
    );
    println!(
        "{:<26} {:>13} {:>13} {:>11} {:>7} {:>11} {:>5}",
        "model", "bridged", "vol ratio", "angle", "genus", "s (median)", "ok"
    );
    for (label, path, flags) in rows {
        if !options.selected(&label) {
            continue;
        }
        let outcomes = row(
            &binaries,
            &path,
            &flags,
            options.runs,
            &scratch,
            &label.replace([' ', '@'], "_"),
            points.as_deref(),
        );
        let each = |f: &dyn Fn(&Outcome) -> String| {
            outcomes
                .iter()
                .map(|o| o.as_ref().map_or("err".to_string(), f))
                .collect::<Vec<_>>()
                .join(" ")
        };
        println!(
            "{:<26} {:>13} {:>13} {:>11} {:>7} {:>11} {:>5}",
            label,
            each(&|o| figure(o.bridged)),
            each(&|o| figure(o.ratio)),
            each(&|o| format!("{:.1}", o.angle)),
            each(&|o| o.genus.to_string()),
            each(&|o| format!("{:.2}", median(o.seconds.clone()))),
            each(&|o| if o.passed { "y" } else { "n" }.to_string()),
        );
        for o in &outcomes {
            if let Err(e) = o {
                println!("    {label}: {e}");
            }
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
}
