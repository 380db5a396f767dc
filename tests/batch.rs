//! `obbcage batch`: each model in its own process, each end a line at once. A garbage file, a
//! child that crashes and one that hangs cost only themselves; a killed batch keeps its lines;
//! `--resume` redoes nothing that is done; shards cover every input exactly once.
//!
//! Tier: fast (about 6 s in a release build on two cores).

mod common;

use common::{error_lines, repo_model, scratch, BIN};
use obbcage::io::read_mesh;
use obbcage::stages::verify::verify;
use serde_json::Value;
use std::collections::BTreeMap;
use std::fs;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::thread::sleep;
use std::time::{Duration, Instant};

/// A unit cube, the smallest good model (and the smallest file, so the last one a batch runs).
const CUBE: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
f 1 4 3\nf 1 3 2\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";

/// A stand-in child: a model whose name holds "crash" dies of a segfault, "hang" sleeps for a
/// minute; every other model goes to the real tool.
fn stand_in(dir: &Path) -> PathBuf {
    let path = dir.join("child.sh");
    fs::write(
        &path,
        format!(
            "#!/bin/sh\ncase \"$2\" in\n  *crash*) kill -SEGV $$ ;;\n  *hang*) exec sleep 60 ;;\nesac\nexec {BIN} \"$@\"\n"
        ),
    )
    .unwrap();
    fs::set_permissions(&path, fs::Permissions::from_mode(0o755)).unwrap();
    path
}

/// A folder of inputs, largest first: two good models (one in a subfolder), a garbage file, and a file that
/// is no mesh at all, which the search skips.
fn inputs(dir: &Path) -> PathBuf {
    let models = dir.join("models");
    fs::create_dir_all(models.join("more")).unwrap();
    fs::copy(repo_model("eight.off"), models.join("eight.off")).unwrap();
    fs::copy(repo_model("spot.obj"), models.join("more/spot.obj")).unwrap();
    // Larger than the cube, so that a batch runs it before the cube.
    fs::write(
        models.join("garbage.off"),
        "this is not a mesh\n".repeat(20),
    )
    .unwrap();
    fs::write(models.join("notes.txt"), "not searched\n").unwrap();
    models
}

fn batch(dir: &Path, child: Option<&Path>, args: &[&str]) -> Output {
    let mut command = Command::new(BIN);
    command.current_dir(dir).arg("batch").args(args);
    if let Some(child) = child {
        command.env("OBBCAGE_BATCH_CHILD", child);
    }
    command.output().expect("the binary runs")
}

/// The lines of `out/results.jsonl` by input file name.
fn results(out: &Path) -> BTreeMap<String, Value> {
    fs::read_to_string(out.join("results.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let v: Value = serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}"));
            let name = Path::new(v["input"].as_str().unwrap())
                .file_name()
                .unwrap()
                .to_string_lossy()
                .into_owned();
            (name, v)
        })
        .collect()
}

fn assert_verified(dir: &Path, line: &Value) {
    let model = read_mesh(&dir.join(line["input"].as_str().unwrap())).unwrap();
    let cage = read_mesh(&dir.join(line["cage"].as_str().unwrap())).unwrap();
    let v = verify(&cage, &model).unwrap();
    assert!(v.passed(), "{}: {:?}", line["input"], v.failures());
}

#[test]
fn every_model_gets_its_status_and_the_batch_goes_on() {
    let dir = scratch("statuses");
    let models = inputs(&dir);
    fs::write(models.join("crash.obj"), CUBE).unwrap();
    fs::write(models.join("hang.obj"), CUBE).unwrap();
    let child = stand_in(&dir);
    let start = Instant::now();
    let out = batch(
        &dir,
        Some(&child),
        &[
            "models",
            "--out-dir",
            "out",
            "--jobs",
            "2",
            "--timeout",
            "3",
        ],
    );
    assert!(
        start.elapsed() < Duration::from_secs(30),
        "the hang was not cut short"
    );
    assert_eq!(out.status.code(), Some(1), "{:?}", error_lines(&out));
    let lines = results(&dir.join("out"));
    let status: BTreeMap<&str, &str> = lines
        .iter()
        .map(|(k, v)| (k.as_str(), v["status"].as_str().unwrap()))
        .collect();
    let expected = BTreeMap::from([
        ("crash.obj", "crashed"),
        ("eight.off", "ok"),
        ("garbage.off", "bad-input"),
        ("hang.obj", "timeout"),
        ("spot.obj", "ok"),
    ]);
    assert_eq!(status, expected);
    assert_eq!(lines["crash.obj"]["signal"], 11);
    assert_eq!(lines["garbage.off"]["exit_code"], 2);
    assert!(lines["garbage.off"]["message"]
        .as_str()
        .unwrap()
        .contains("garbage.off"));
    assert!(lines["hang.obj"]["seconds"].as_f64().unwrap() >= 3.0);
    for name in ["eight.off", "spot.obj"] {
        let line = &lines[name];
        assert_verified(&dir, line);
        assert!(
            line["metrics"]["volume_ratio"].as_f64().unwrap() > 1.0,
            "{line}"
        );
        assert!(line["peak_memory_mib"].as_f64().unwrap() > 0.0, "{line}");
        assert_eq!(line["hash"].as_str().unwrap().len(), "fnv1a64:".len() + 16);
    }
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(
        summary.contains("timeout") && summary.contains("largest volume ratios"),
        "{summary}"
    );
}

#[test]
fn a_model_past_the_timeout_is_killed() {
    // The real tool, no stand-in: the armadillo on a fine grid takes seconds.
    let dir = scratch("timeout");
    let armadillo = repo_model("armadillo.obj");
    let out = batch(
        &dir,
        None,
        &[
            armadillo.to_str().unwrap(),
            "--out-dir",
            "out",
            "--timeout",
            "0.2",
            "--resolution",
            "160",
        ],
    );
    assert_eq!(out.status.code(), Some(1));
    let line = &results(&dir.join("out"))["armadillo.obj"];
    assert_eq!(line["status"], "timeout", "{line}");
    assert!(line["cage"].is_null());
}

fn line_count(path: &Path) -> usize {
    fs::read_to_string(path).map_or(0, |t| t.lines().count())
}

#[test]
fn a_killed_batch_keeps_its_lines_and_resume_finishes_it_then_redoes_nothing() {
    let dir = scratch("killed");
    let models = inputs(&dir);
    fs::write(models.join("hang.obj"), CUBE).unwrap();
    let child = stand_in(&dir);
    // One job, the largest files first: the hang (the smallest) runs last.
    let mut running = Command::new(BIN)
        .current_dir(&dir)
        .args(["batch", "models", "--out-dir", "out", "--jobs", "1"])
        .env("OBBCAGE_BATCH_CHILD", &child)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let record = dir.join("out/results.jsonl");
    let start = Instant::now();
    while line_count(&record) < 3 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the batch made no progress"
        );
        sleep(Duration::from_millis(20));
    }
    sleep(Duration::from_millis(200));
    running.kill().unwrap();
    running.wait().unwrap();
    let lines = results(&dir.join("out"));
    assert_eq!(lines.len(), 3, "{lines:?}");
    assert!(!lines.contains_key("hang.obj"));
    assert_verified(&dir, &lines["spot.obj"]);

    // Without the stand-in the cube is a good model: only it runs.
    let out = batch(&dir, None, &["models", "--out-dir", "out", "--resume"]);
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(summary.contains("1 run, 3 skipped"), "{summary}");
    assert_eq!(results(&dir.join("out"))["hang.obj"]["status"], "ok");

    // A finished batch resumed redoes nothing, and keeps its record as it was.
    let before = fs::read(&record).unwrap();
    let start = Instant::now();
    let out = batch(&dir, None, &["models", "--out-dir", "out", "--resume"]);
    assert!(start.elapsed() < Duration::from_secs(5));
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(summary.contains("0 run, 4 skipped"), "{summary}");
    assert_eq!(fs::read(&record).unwrap(), before);

    // Without --resume, a folder that holds a record is refused.
    let out = batch(&dir, None, &["models", "--out-dir", "out"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(error_lines(&out)[0].contains("--resume"));
}

#[test]
fn shards_cover_every_input_exactly_once_and_the_summary_joins_them() {
    let dir = scratch("shards");
    let models = inputs(&dir);
    fs::create_dir_all(models.join("again")).unwrap();
    // The same stem twice: each keeps its own files.
    fs::copy(repo_model("eight.off"), models.join("again/eight.off")).unwrap();
    fs::write(models.join("cube.obj"), CUBE).unwrap();
    let list = "# a list of inputs\nmodels/cube.obj\n\nmodels/again/eight.off\n";
    fs::write(dir.join("list.txt"), list).unwrap();
    let mut seen = Vec::new();
    let mut cages = Vec::new();
    for k in 0..3 {
        let out_dir = format!("out/shard-{k}");
        let shard = format!("{k}/3");
        batch(
            &dir,
            None,
            &[
                "models",
                "@list.txt",
                "--out-dir",
                &out_dir,
                "--shard",
                &shard,
            ],
        );
        for line in results(&dir.join(&out_dir)).values() {
            seen.push(line["input"].as_str().unwrap().to_string());
            if let Some(c) = line["cage"].as_str() {
                cages.push(
                    Path::new(c)
                        .file_name()
                        .unwrap()
                        .to_string_lossy()
                        .into_owned(),
                );
            }
        }
    }
    seen.sort();
    let expected = [
        "models/again/eight.off",
        "models/cube.obj",
        "models/eight.off",
        "models/garbage.off",
        "models/more/spot.obj",
    ];
    assert_eq!(seen, expected);
    cages.sort();
    assert_eq!(
        cages,
        [
            "cube.cage.obj",
            "eight-2.cage.obj",
            "eight.cage.obj",
            "spot.cage.obj"
        ]
    );
    let out = Command::new(BIN)
        .current_dir(&dir)
        .args([
            "batch",
            "--summary",
            "out/shard-0",
            "out/shard-1",
            "out/shard-2",
        ])
        .output()
        .unwrap();
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(summary.starts_with("5 models"), "{summary}");
    assert!(summary.contains("ok              4"), "{summary}");
    assert_eq!(
        out.status.code(),
        Some(1),
        "a bad input makes the summary exit 1"
    );
}

#[test]
fn bad_batch_flags_are_refused_before_any_work() {
    let dir = scratch("flags");
    inputs(&dir);
    for (args, problem) in [
        (
            vec!["models", "--out-dir", "o", "--shard", "3/3"],
            "--shard",
        ),
        (vec!["models", "--out-dir", "o", "--jobs", "0"], "--jobs"),
        (
            vec!["models", "--out-dir", "o", "--timeout", "0"],
            "--timeout",
        ),
        (vec!["nowhere", "--out-dir", "o"], "nowhere"),
        (vec!["models", "--out-dir", "o", "--eta", "7"], "eta"),
    ] {
        let out = batch(&dir, None, &args);
        let errors = error_lines(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {errors:?}");
        assert!(
            errors.len() == 1 && errors[0].contains(problem),
            "{args:?}: {errors:?}"
        );
        assert!(!dir.join("o").exists(), "{args:?}: a folder was made");
    }
}

#[test]
fn the_batchs_own_outputs_are_never_its_inputs() {
    let dir = scratch("own");
    fs::create_dir_all(dir.join("models")).unwrap();
    fs::copy(repo_model("eight.off"), dir.join("models/eight.off")).unwrap();
    for resume in [false, true] {
        let mut args = vec!["models", "--out-dir", "models/out"];
        if resume {
            args.push("--resume");
        }
        let out = batch(&dir, None, &args);
        assert_eq!(out.status.code(), Some(0), "{:?}", error_lines(&out));
    }
    // The cage written into models/out the first time is not searched the second time.
    let lines = results(&dir.join("models/out"));
    assert_eq!(lines.keys().collect::<Vec<_>>(), ["eight.off"]);
}

/// A stand-in child that writes its arguments, one run a line, to `args.log` beside it, then
/// runs the real tool.
fn recorder(dir: &Path) -> PathBuf {
    let path = dir.join("record.sh");
    let log = dir.join("args.log");
    fs::write(
        &path,
        format!(
            "#!/bin/sh\necho \"$*\" >> '{}'\nexec {BIN} \"$@\"\n",
            log.display()
        ),
    )
    .unwrap();
    fs::set_permissions(&path, fs::Permissions::from_mode(0o755)).unwrap();
    path
}

#[test]
fn several_runs_at_once_get_one_thread_each() {
    // Two models at once keep both cores busy, so each run's shrink flow gets one thread; one
    // at a time keeps the default, and a --threads given is passed on as it is.
    for (jobs, given, expected) in [
        ("2", None, Some("--threads 1")),
        ("1", None, None),
        ("2", Some("2"), Some("--threads 2")),
    ] {
        let dir = scratch(&format!("threads-{jobs}-{}", given.unwrap_or("none")));
        let models = dir.join("models");
        fs::create_dir_all(&models).unwrap();
        fs::write(models.join("a.obj"), CUBE).unwrap();
        fs::write(models.join("b.obj"), CUBE).unwrap();
        let child = recorder(&dir);
        let mut args = vec!["models", "--out-dir", "out", "--jobs", jobs];
        if let Some(threads) = given {
            args.extend(["--threads", threads]);
        }
        let out = batch(&dir, Some(&child), &args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let log = fs::read_to_string(dir.join("args.log")).unwrap();
        let runs: Vec<&str> = log.lines().collect();
        assert_eq!(runs.len(), 2, "{log}");
        for run in runs {
            assert!(run.starts_with("generate "), "{run}");
            assert_eq!(
                run.matches("--threads").count(),
                expected.is_some() as usize,
                "{run}"
            );
            if let Some(flag) = expected {
                assert!(run.contains(flag), "{run}");
            }
        }
    }
}

#[test]
fn resume_runs_again_a_model_recorded_with_other_flags_and_says_so() {
    let dir = scratch("reflagged");
    let models = dir.join("models");
    fs::create_dir_all(&models).unwrap();
    fs::write(models.join("cube.obj"), CUBE).unwrap();
    fs::copy(repo_model("eight.off"), models.join("eight.off")).unwrap();
    let vertices = |dir: &Path, stem: &str| {
        read_mesh(&dir.join(format!("out/{stem}.cage.obj")))
            .unwrap()
            .positions()
            .len()
    };
    let out = batch(&dir, None, &["models", "--out-dir", "out"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let free = vertices(&dir, "eight");
    let hash = results(&dir.join("out"))["eight.off"]["params_hash"].clone();
    assert!(
        hash.as_str().is_some_and(|h| h.starts_with("fnv1a64:")),
        "{hash}"
    );

    // Other flags: both models run again, with them, and the resume line says why.
    let flags = [
        "models",
        "--out-dir",
        "out",
        "--resume",
        "--max-vertices",
        "20",
    ];
    let out = batch(&dir, None, &flags);
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(stdout.contains("2 run, 0 skipped"), "{stdout}");
    assert!(
        stderr.contains("2 recorded with other flags, run again with these"),
        "{stderr}"
    );
    let budget = vertices(&dir, "eight");
    assert!(
        budget <= 20 && budget < free,
        "{budget} vertices, {free} without a budget"
    );
    assert_ne!(results(&dir.join("out"))["eight.off"]["params_hash"], hash);

    // The same flags again: nothing runs; a flag at its default value changes nothing.
    let out = batch(&dir, None, &flags);
    assert!(String::from_utf8_lossy(&out.stdout).contains("0 run, 2 skipped"));
    let mut with_default = flags.to_vec();
    with_default.extend(["--resolution", "48"]);
    let out = batch(&dir, None, &with_default);
    assert!(String::from_utf8_lossy(&out.stdout).contains("0 run, 2 skipped"));
}
