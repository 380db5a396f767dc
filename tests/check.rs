//! `obbcage check`: any cage judged by the checks and figures `generate` gives its own. It
//! agrees with `generate` on our cages, and refuses a cage that cuts into the model and a cage
//! that intersects itself, saying where.
//!
//! Tier: fast (about 4 s in a release build on two cores).

mod common;

use common::{error_lines, repo_model, run, scratch};
use obbcage::io::{read_mesh, write_mesh};
use obbcage::Mesh;
use serde_json::Value;
use std::fs;
use std::path::Path;

/// Generates the cage of a shipped model into `dir` (`NAME.cage.obj`, `NAME.gen.json`).
fn generate(dir: &Path, model: &str) -> (String, Value) {
    let stem = model.split('.').next().unwrap();
    let cage = format!("{stem}.cage.obj");
    let report = format!("{stem}.gen.json");
    let out = run(
        dir,
        &[
            "generate",
            repo_model(model).to_str().unwrap(),
            "-o",
            &cage,
            "--report",
            &report,
            "-q",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json = serde_json::from_slice(&fs::read(dir.join(&report)).unwrap()).unwrap();
    (cage, json)
}

/// Runs `check MODEL CAGE --json` and returns the exit code and the report.
fn check(dir: &Path, model: &str, cage: &str) -> (Option<i32>, Value, Vec<String>) {
    let out = run(
        dir,
        &["check", repo_model(model).to_str().unwrap(), cage, "--json"],
    );
    let report = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stderr)));
    (out.status.code(), report, error_lines(&out))
}

#[test]
fn check_agrees_with_generate_on_our_cages() {
    let dir = scratch("agrees");
    for model in ["homer.off", "spot.obj", "tsttorusmodel.off"] {
        let (cage, generated) = generate(&dir, model);
        let (code, checked, errors) = check(&dir, model, &cage);
        assert_eq!(code, Some(0), "{model}: {errors:?}");
        assert_eq!(checked["passed"], true, "{model}");
        assert_eq!(
            checked["verification"], generated["verification"],
            "{model}"
        );
        // The same figures under the same keys; only the box count is the pipeline's.
        let (g, c) = (&generated["metrics"], &checked["metrics"]);
        for (key, value) in g.as_object().unwrap() {
            if key != "obbs" {
                assert_eq!(&c[key], value, "{model}: metrics.{key}");
            }
        }
        for key in [
            "input", "output", "passed", "failures", "params", "timings", "info",
        ] {
            assert!(checked.get(key).is_some(), "{model}: no {key}");
        }
        assert_eq!(
            checked["info"]["initial_box_diagonal"], generated["info"]["initial_box_diagonal"],
            "{model}"
        );
    }
}

/// `mesh` with every position mapped by `f`.
fn mapped(mesh: &Mesh, f: impl Fn([f64; 3]) -> [f64; 3]) -> Mesh {
    let positions = mesh.positions().iter().map(|&p| f(p)).collect();
    Mesh::new(positions, mesh.triangles().to_vec()).unwrap()
}

fn centroid(mesh: &Mesh) -> [f64; 3] {
    let n = mesh.positions().len() as f64;
    let sum = mesh
        .positions()
        .iter()
        .fold([0.0; 3], |s, p| [s[0] + p[0], s[1] + p[1], s[2] + p[2]]);
    sum.map(|c| c / n)
}

#[test]
fn a_cage_that_cuts_into_the_model_fails_and_says_by_how_much() {
    let dir = scratch("cuts");
    let (cage, _) = generate(&dir, "homer.off");
    let mesh = read_mesh(&dir.join(&cage)).unwrap();
    let c = centroid(&mesh);
    let shrunk = mapped(&mesh, |p| [0, 1, 2].map(|k| c[k] + 0.7 * (p[k] - c[k])));
    write_mesh(&dir.join("shrunk.obj"), &shrunk).unwrap();
    let (code, report, errors) = check(&dir, "homer.off", "shrunk.obj");
    assert_eq!(code, Some(1), "{report}");
    assert_eq!(report["passed"], false);
    assert!(report["verification"]["cage_model_pairs"].as_u64().unwrap() > 0);
    let d = &report["verification"]["diagnosis"];
    let outside = d["outside_vertices"].as_u64().unwrap();
    assert!(outside > 0 && outside < 5103, "{d}");
    assert!(
        d["farthest_outside"]["distance"].as_f64().unwrap() > 0.0,
        "{d}"
    );
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(
        errors[0].contains("shrunk.obj") && errors[0].contains("meet model"),
        "{errors:?}"
    );
}

#[test]
fn a_self_intersecting_cage_fails_and_names_the_worst_pair() {
    let dir = scratch("self");
    let (cage, _) = generate(&dir, "spot.obj");
    let mesh = read_mesh(&dir.join(&cage)).unwrap();
    // The cage and a copy of it shifted by a tenth of its size: two shells that cross.
    let shift = 0.1
        * mesh
            .positions()
            .iter()
            .map(|p| p[0])
            .fold(f64::MIN, f64::max)
        - 0.1
            * mesh
                .positions()
                .iter()
                .map(|p| p[0])
                .fold(f64::MAX, f64::min);
    let moved = mapped(&mesh, |p| [p[0] + shift, p[1], p[2]]);
    let n = mesh.positions().len() as u32;
    let both = Mesh::new(
        [mesh.positions(), moved.positions()].concat(),
        mesh.triangles()
            .iter()
            .copied()
            .chain(moved.triangles().iter().map(|t| t.map(|i| i + n)))
            .collect(),
    )
    .unwrap();
    write_mesh(&dir.join("crossing.obj"), &both).unwrap();
    let (code, report, errors) = check(&dir, "spot.obj", "crossing.obj");
    assert_eq!(code, Some(1), "{report}");
    let pairs = report["verification"]["self_intersecting_pairs"]
        .as_u64()
        .unwrap();
    assert!(pairs > 0);
    let worst = &report["verification"]["diagnosis"]["worst_self_intersection"];
    let t = worst["triangles"].as_array().unwrap();
    assert!(t[0].as_u64() < t[1].as_u64(), "{worst}");
    assert!(worst["extent"].as_f64().unwrap() > 0.0, "{worst}");
    assert!(
        errors[0].contains("self-intersecting") && errors[0].contains("worst"),
        "{errors:?}"
    );
}

#[test]
fn bad_input_gets_exit_2_and_one_line() {
    let dir = scratch("bad");
    let (cage, _) = generate(&dir, "spot.obj");
    fs::write(
        dir.join("points.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n",
    )
    .unwrap();
    fs::write(dir.join("line.obj"), "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n").unwrap();
    let spot = repo_model("spot.obj");
    let spot = spot.to_str().unwrap();
    for (args, problem) in [
        (vec![spot, "missing.obj"], "missing.obj"),
        (vec![spot, "points.obj"], "no faces"),
        (vec!["line.obj", cage.as_str()], "one line"),
        (
            vec![spot, cage.as_str(), "--min-clearance", "nan"],
            "clearance",
        ),
        (vec![spot, cage.as_str(), "--report", "r.txt"], "r.txt"),
    ] {
        let mut all = vec!["check"];
        all.extend(&args);
        let out = run(&dir, &all);
        let errors = error_lines(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {errors:?}");
        assert_eq!(errors.len(), 1, "{args:?}");
        assert!(errors[0].contains(problem), "{args:?}: {errors:?}");
    }
    assert!(!dir.join("r.txt").exists());
}

#[test]
fn a_model_and_cage_given_the_other_way_round_are_named_swapped() {
    let dir = scratch("swapped");
    let model = repo_model("tsttorusmodel.off");
    fs::write(dir.join("box.obj"), common::box_around(&model)).unwrap();
    let m = model.to_str().unwrap();
    let out = run(&dir, &["check", m, "box.obj", "-q"]);
    assert_eq!(out.status.code(), Some(0), "{:?}", error_lines(&out));
    let out = run(&dir, &["check", "box.obj", m, "-q"]);
    assert_eq!(out.status.code(), Some(2));
    let lines = error_lines(&out);
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert!(
        lines[0].contains("the two look swapped (obbcage check MODEL CAGE)"),
        "{}",
        lines[0]
    );
}

#[test]
fn a_folded_cage_is_judged_not_a_signal() {
    // Found by the fuzz harness (issue 36): one vertex of a box cage pulled out along y folds
    // two of its coplanar bottom triangles over each other; measuring their overlap in doubles
    // made NaN points and GMP raised SIGFPE (exit 136).
    let dir = scratch("folded");
    let model = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\n\
                 f 1 3 4\nf 1 4 2\nf 5 6 8\nf 5 8 7\nf 1 2 6\nf 1 6 5\nf 3 7 8\nf 3 8 4\n\
                 f 1 5 7\nf 1 7 3\nf 2 4 8\nf 2 8 6\n";
    fs::write(dir.join("model.obj"), model).unwrap();
    let cage = model
        .replace("v 0 0 0\n", "v -0.5 -0.5 -0.5\n")
        .replace("v 1 0 0\n", "v 1.5 100 -0.5\n")
        .replace("v 0 1 0\n", "v -0.5 1.5 -0.5\n")
        .replace("v 1 1 0\n", "v 1.5 1.5 -0.5\n")
        .replace("v 0 0 1\n", "v -0.5 -0.5 1.5\n")
        .replace("v 1 0 1\n", "v 1.5 -0.5 1.5\n")
        .replace("v 0 1 1\n", "v -0.5 1.5 1.5\n")
        .replace("v 1 1 1\n", "v 1.5 1.5 1.5\n");
    fs::write(dir.join("cage.obj"), cage).unwrap();
    let out = run(&dir, &["check", "model.obj", "cage.obj", "-q"]);
    assert_eq!(out.status.code(), Some(1), "{:?}", out.status);
    let lines = error_lines(&out);
    assert!(lines[0].contains("self-intersect"), "{lines:?}");
}
