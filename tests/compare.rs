//! `obbcage compare A B`: the table rows, the JSON summary and the exit codes, on records
//! written in the format of `obbcage batch` and on two real batch runs of a small model.

use serde_json::{json, Value};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_obbcage");

/// A fresh folder for one test.
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("obbcage-compare-{test}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

fn run(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .current_dir(dir)
        .output()
        .expect("obbcage runs")
}

/// A model's outcome in a run: its status, and for a cage its vertices, volume ratio, smallest
/// angle (in its report) and seconds.
struct Model<'a> {
    name: &'a str,
    status: &'a str,
    cage: Option<(u64, f64, f64)>,
    seconds: f64,
}

fn ok<'a>(name: &'a str, vertices: u64, ratio: f64, angle: f64, seconds: f64) -> Model<'a> {
    Model {
        name,
        status: "ok",
        cage: Some((vertices, ratio, angle)),
        seconds,
    }
}

fn failed(name: &str, seconds: f64) -> Model<'_> {
    Model {
        name,
        status: "failed",
        cage: None,
        seconds,
    }
}

/// Writes `dir/results.jsonl` (one line per model, in the batch's format) and the reports the
/// lines name, in `dir`.
fn record(dir: &Path, models: &[Model]) {
    fs::create_dir_all(dir).unwrap();
    let mut text = String::new();
    for m in models {
        let report = dir.join(format!("{}.report.json", m.name));
        let metrics = m.cage.map(|(vertices, ratio, angle)| {
            let metrics = json!({"cage_vertices": vertices, "volume_ratio": ratio, "obbs": 4});
            let report_json = json!({
                "passed": m.status == "ok",
                "metrics": metrics,
                "info": {"improve": {"after": {"min_angle_deg": angle}}},
            });
            fs::write(&report, report_json.to_string()).unwrap();
            metrics
        });
        let line = json!({
            "input": format!("models/{}.off", m.name),
            "bytes": 100,
            "hash": "fnv1a64:0000000000000000",
            "status": m.status,
            "exit_code": if m.status == "ok" { 0 } else { 1 },
            "signal": null,
            "seconds": m.seconds,
            "peak_memory_mib": 12.5,
            "cage": m.cage.map(|_| format!("{}.cage.obj", m.name)),
            "report": m.cage.map(|_| report.to_string_lossy().into_owned()),
            "log": format!("{}.log", m.name),
            "metrics": metrics,
            "message": if m.status == "ok" { Value::Null } else { json!("verification failed") },
        });
        text.push_str(&line.to_string());
        text.push('\n');
    }
    fs::write(dir.join("results.jsonl"), text).unwrap();
}

/// The table row of `model` in the standard output.
fn row<'a>(stdout: &'a str, model: &str) -> &'a str {
    let path = format!("models/{model}.off");
    stdout
        .lines()
        .find(|l| l.split_whitespace().next() == Some(path.as_str()))
        .unwrap_or_else(|| panic!("no row for {model} in:\n{stdout}"))
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

#[test]
fn a_lost_verified_cage_exits_1_and_is_marked() {
    let dir = scratch("lost");
    record(
        &dir.join("a"),
        &[
            ok("cube", 20, 1.5, 16.0, 2.0),
            ok("horse", 40, 1.8, 15.5, 4.0),
            ok("homer", 50, 1.6, 15.0, 3.0),
        ],
    );
    record(
        &dir.join("b"),
        &[
            ok("cube", 22, 1.2, 17.0, 1.0),
            failed("horse", 9.0),
            ok("teapot", 30, 1.4, 15.2, 1.0),
        ],
    );
    let out = run(
        &dir,
        &[
            "compare",
            "a/results.jsonl",
            "b/results.jsonl",
            "--json",
            "summary.json",
        ],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stdout}\n{stderr}");
    assert!(stderr.contains("models/horse.off"), "{stderr}");

    let horse = row(&stdout, "horse");
    assert!(horse.contains("LOST"), "{horse}");
    assert!(horse.contains("failed*"), "{horse}");
    assert!(row(&stdout, "homer").contains("only A"), "{stdout}");
    assert!(row(&stdout, "teapot").contains("only B"), "{stdout}");
    let cube = row(&stdout, "cube");
    assert!(cube.contains("20 -> 22 (+2)"), "{cube}");
    assert!(cube.contains("1.500 -> 1.200 (x0.800)"), "{cube}");
    assert!(cube.contains("16.0 -> 17.0 (+1.0)"), "{cube}");
    assert!(cube.contains("2.00 -> 1.00 (x0.500)"), "{cube}");

    let summary: Value = serde_json::from_slice(&fs::read(dir.join("summary.json")).unwrap())
        .expect("the summary is JSON");
    assert_eq!(summary["models"], 4);
    assert_eq!(summary["both_ok"], 1);
    assert_eq!(summary["lost"], 1);
    assert_eq!(summary["gained"], 0);
    assert_eq!(summary["only_a"], 1);
    assert_eq!(summary["only_b"], 1);
    assert_eq!(summary["lost_models"], json!(["models/horse.off"]));
    let medians = &summary["median_b_over_a"];
    assert!(
        close(medians["vertices"].as_f64().unwrap(), 1.1),
        "{medians}"
    );
    assert!(
        close(medians["volume_ratio"].as_f64().unwrap(), 0.8),
        "{medians}"
    );
    assert!(
        close(medians["min_angle"].as_f64().unwrap(), 17.0 / 16.0),
        "{medians}"
    );
    assert!(
        close(medians["seconds"].as_f64().unwrap(), 0.5),
        "{medians}"
    );
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_gained_cage_exits_0_and_the_json_goes_to_standard_output() {
    let dir = scratch("gained");
    record(
        &dir.join("a"),
        &[
            failed("cube", 1.0),
            ok("horse", 40, 2.0, 15.0, 4.0),
            ok("homer", 50, 1.5, 15.0, 2.0),
        ],
    );
    record(
        &dir.join("b"),
        &[
            ok("cube", 20, 1.5, 16.0, 2.0),
            ok("horse", 20, 1.0, 15.0, 2.0),
            ok("homer", 100, 1.5, 30.0, 2.0),
        ],
    );
    // Folders stand for their results.jsonl.
    let out = run(&dir, &["compare", "a", "b", "--json", "-"]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let summary: Value = serde_json::from_slice(&out.stdout).expect("only JSON on stdout");
    assert_eq!(summary["models"], 3);
    assert_eq!(summary["both_ok"], 2);
    assert_eq!(summary["lost"], 0);
    assert_eq!(summary["gained"], 1);
    assert_eq!(summary["gained_models"], json!(["models/cube.off"]));
    // Two models in both: the medians are the means of their two ratios.
    let medians = &summary["median_b_over_a"];
    assert!(
        close(medians["vertices"].as_f64().unwrap(), 1.25),
        "{medians}"
    );
    assert!(
        close(medians["volume_ratio"].as_f64().unwrap(), 0.75),
        "{medians}"
    );
    assert!(
        close(medians["min_angle"].as_f64().unwrap(), 1.5),
        "{medians}"
    );
    assert!(
        close(medians["seconds"].as_f64().unwrap(), 0.75),
        "{medians}"
    );

    // The table, without --json, marks the gain.
    let out = run(&dir, &["compare", "a", "b"]);
    assert_eq!(out.status.code(), Some(0));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(row(&stdout, "cube").contains("gained"), "{stdout}");
    assert!(!row(&stdout, "horse").contains("LOST"), "{stdout}");
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_later_line_supersedes_an_earlier_one() {
    let dir = scratch("later");
    record(&dir.join("a"), &[ok("cube", 20, 1.5, 16.0, 2.0)]);
    // B timed out on the cube, then made it on --resume: its last line counts.
    record(
        &dir.join("b"),
        &[
            Model {
                name: "cube",
                status: "timeout",
                cage: None,
                seconds: 300.0,
            },
            ok("cube", 20, 1.5, 16.0, 2.0),
        ],
    );
    let out = run(&dir, &["compare", "a", "b", "--json", "-"]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let summary: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (summary["models"].clone(), summary["both_ok"].clone()),
        (json!(1), json!(1))
    );
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_exits_2_naming_the_file_and_line() {
    let dir = scratch("bad");
    record(&dir.join("a"), &[ok("cube", 20, 1.5, 16.0, 2.0)]);

    let out = run(&dir, &["compare", "a", "missing"]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("missing"), "{stderr}");

    let good = fs::read_to_string(dir.join("a/results.jsonl")).unwrap();
    fs::create_dir_all(dir.join("b")).unwrap();
    fs::write(
        dir.join("b/results.jsonl"),
        format!("{good}{{\"input\": 3}}\n"),
    )
    .unwrap();
    let out = run(&dir, &["compare", "a", "b"]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("b/results.jsonl:2:"), "{stderr}");
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn two_real_batch_runs_of_one_model_compare_equal() {
    let dir = scratch("real");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/eight.off");
    let model = model.to_str().unwrap();
    for out_dir in ["a", "b"] {
        let out = run(
            &dir,
            &[
                "batch",
                model,
                "--out-dir",
                out_dir,
                "--jobs",
                "1",
                "--threads",
                "1",
            ],
        );
        assert_eq!(out.status.code(), Some(0), "{out:?}");
    }
    let out = run(&dir, &["compare", "a", "b", "--json", "-"]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let summary: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["both_ok"], 1);
    let medians = &summary["median_b_over_a"];
    // The same cage twice: the same vertices, volume and angle; only the time may differ.
    for key in ["vertices", "volume_ratio", "min_angle"] {
        assert_eq!(medians[key].as_f64(), Some(1.0), "{key}: {medians}");
    }
    assert!(medians["seconds"].as_f64().unwrap() > 0.0);
    fs::remove_dir_all(&dir).unwrap();
}
