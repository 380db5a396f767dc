//! The `obbcage` command as a user meets it: a good run writes a verified cage, deterministically;
//! every kind of bad input gets one line naming the file and the problem, exit code 2, no output
//! file, and the input untouched.
//!
//! Tier: fast (about 30 s in a release build on two cores).

mod common;

use common::{error_lines, files_in, repo_model, run, scratch, BIN};
use obbcage::io::read_mesh;
use obbcage::stages::verify::verify;
use std::fs;
use std::path::Path;

/// Runs `generate` on `input` (a file inside `dir`) and checks the bad-input contract: exit 2,
/// one stderr line naming the file and containing `problem`, no new file, input unchanged.
fn assert_refused(dir: &Path, input: &str, problem: &str, extra: &[&str]) {
    let before = files_in(dir);
    let bytes = fs::read(dir.join(input)).ok();
    let mut args = vec![
        "generate",
        input,
        "-o",
        "out.obj",
        "--report",
        "out.json",
        "--obbs",
        "boxes.json",
    ];
    args.extend_from_slice(extra);
    let out = run(dir, &args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{input}: exit code; stderr: {stderr}"
    );
    // Stage lines may precede it; the error itself is one line.
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("obbcage: error:"))
        .collect();
    assert_eq!(
        lines.len(),
        1,
        "{input}: expected one error line, got: {stderr}"
    );
    assert!(
        lines[0].contains(input),
        "{input}: message does not name the file: {}",
        lines[0]
    );
    assert!(
        lines[0].contains(problem),
        "{input}: message lacks {problem:?}: {}",
        lines[0]
    );
    assert!(!stderr.contains("panicked"), "{input}: panic: {stderr}");
    assert_eq!(
        files_in(dir),
        before,
        "{input}: a file was written or removed"
    );
    assert_eq!(
        fs::read(dir.join(input)).ok(),
        bytes,
        "{input}: the input changed"
    );
}

#[test]
fn a_good_run_writes_a_verified_cage_and_its_reports() {
    let dir = scratch("good");
    let model = repo_model("eight.off");
    let out = run(
        &dir,
        &[
            "generate",
            model.to_str().unwrap(),
            "-o",
            "eight.cage.off",
            "--report",
            "r.json",
            "--obbs",
            "b.json",
            "--obbs",
            "b.obj",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stages = String::from_utf8_lossy(&out.stderr);
    for stage in ["load", "voxelize", "tree", "union", "verify", "wrote"] {
        assert!(
            stages.lines().any(|l| l.starts_with(stage)),
            "no {stage} line in:\n{stages}"
        );
    }
    let cage = read_mesh(&dir.join("eight.cage.off")).unwrap();
    let input = read_mesh(&model).unwrap();
    let v = verify(&cage, &input).unwrap();
    assert!(v.passed(), "the written cage fails: {:?}", v.failures());

    let report: serde_json::Value =
        serde_json::from_slice(&fs::read(dir.join("r.json")).unwrap()).unwrap();
    assert_eq!(report["passed"], true);
    assert_eq!(
        report["metrics"]["cage_vertices"].as_u64(),
        Some(cage.positions().len() as u64)
    );
    assert_eq!(report["verification"]["self_intersecting_pairs"], 0);
    let boxes: serde_json::Value =
        serde_json::from_slice(&fs::read(dir.join("b.json")).unwrap()).unwrap();
    let n = report["metrics"]["obbs"].as_u64().unwrap() as usize;
    assert_eq!(boxes["boxes"].as_array().unwrap().len(), n);
    for key in ["center", "axes", "half_extents", "id", "parent", "depth"] {
        assert!(
            boxes["boxes"][0].get(key).is_some(),
            "box entry lacks {key}"
        );
    }
    let solid_triangles: usize = boxes["solids"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["triangles"].as_array().unwrap().len())
        .sum();
    assert!(solid_triangles >= 12, "no solids in the OBB file");
    assert_eq!(
        read_mesh(&dir.join("b.obj")).unwrap().triangles().len(),
        solid_triangles
    );
}

#[test]
fn the_same_input_gives_the_same_bytes() {
    let dir = scratch("determinism");
    let model = repo_model("tsttorusmodel.off");
    let m = model.to_str().unwrap();
    for name in ["a.obj", "b.obj"] {
        let out = run(&dir, &["generate", m, "-o", name, "-q"]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let same = fs::read(dir.join("a.obj")).unwrap() == fs::read(dir.join("b.obj")).unwrap();
    assert!(same, "two runs wrote different cages");
}

#[test]
fn one_thread_and_two_give_the_same_bytes() {
    // The shrink flow on two threads plans four moves at once and keeps each only where the
    // moves made before it cannot have changed it: the cage must be the one of a single thread.
    let dir = scratch("threads");
    let model = repo_model("homer.off");
    let m = model.to_str().unwrap();
    for (name, threads) in [("one.obj", "1"), ("two.obj", "2")] {
        let out = run(
            &dir,
            &[
                "generate",
                m,
                "-o",
                name,
                "-q",
                "--min-vertices",
                "100",
                "--max-vertices",
                "100",
                "--threads",
                threads,
            ],
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let one = fs::read(dir.join("one.obj")).unwrap();
    assert!(one.len() > 1000, "no cage written");
    assert!(
        one == fs::read(dir.join("two.obj")).unwrap(),
        "one thread and two wrote different cages"
    );
}

#[test]
fn the_default_output_name_follows_the_model() {
    let dir = scratch("default-name");
    let out = run(
        &dir,
        &[
            "generate",
            repo_model("tsttorusmodel.off").to_str().unwrap(),
            "--json",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(dir.join("tsttorusmodel.cage.obj").is_file());
    let report: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("--json prints the report");
    assert_eq!(report["passed"], true);
    assert!(out.stderr.is_empty(), "--json keeps the terminal quiet");
}

#[test]
fn a_missing_file_is_refused() {
    let dir = scratch("missing");
    assert_refused(&dir, "nothere.off", "cannot read", &[]);
}

#[test]
fn an_unknown_extension_is_refused() {
    let dir = scratch("extension");
    fs::write(dir.join("model.vtk"), "1 2 3\n").unwrap();
    assert_refused(&dir, "model.vtk", "unknown mesh format", &[]);
}

#[test]
fn a_truncated_file_is_refused() {
    let dir = scratch("truncated");
    let full = fs::read(repo_model("tsttorusmodel.off")).unwrap();
    fs::write(dir.join("cut.off"), &full[..full.len() / 2]).unwrap();
    assert_refused(&dir, "cut.off", "cut.off", &[]);
    // A binary STL that promises more triangles than it holds.
    let mut stl = vec![0u8; 80];
    stl.extend_from_slice(&10u32.to_le_bytes());
    stl.extend_from_slice(&[0u8; 50]);
    fs::write(dir.join("cut.stl"), &stl).unwrap();
    assert_refused(&dir, "cut.stl", "cut.stl", &[]);
}

#[test]
fn garbage_is_refused() {
    let dir = scratch("garbage");
    let bytes: Vec<u8> = (0..4096u32)
        .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
        .collect();
    for name in ["junk.off", "junk.obj", "junk.ply", "junk.stl"] {
        fs::write(dir.join(name), &bytes).unwrap();
        assert_refused(&dir, name, name, &[]);
    }
}

#[test]
fn non_finite_coordinates_are_refused() {
    let dir = scratch("nan");
    fs::write(
        dir.join("nan.off"),
        "OFF\n4 1 0\n0 0 0\n1 0 0\n0 1 0\n0 0 NaN\n3 0 1 2\n",
    )
    .unwrap();
    assert_refused(&dir, "nan.off", "non-finite", &[]);
    fs::write(
        dir.join("inf.obj"),
        "v 0 0 0\nv 1 0 inf\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    assert_refused(&dir, "inf.obj", "non-finite", &[]);
}

#[test]
fn out_of_range_indices_are_refused() {
    let dir = scratch("index");
    fs::write(
        dir.join("idx.off"),
        "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
    )
    .unwrap();
    assert_refused(&dir, "idx.off", "refers to vertex", &[]);
}

#[test]
fn an_empty_mesh_is_refused() {
    let dir = scratch("empty");
    fs::write(dir.join("empty.obj"), "# nothing here\n").unwrap();
    assert_refused(&dir, "empty.obj", "no vertices", &[]);
}

#[test]
fn a_point_cloud_with_too_few_points_or_on_a_line_is_refused() {
    let dir = scratch("cloud");
    fs::write(dir.join("three.xyz"), "0 0 0\n1 0 0\n0 1 0\n").unwrap();
    assert_refused(&dir, "three.xyz", "at least 4", &[]);
    fs::write(dir.join("line.xyz"), "0 0 0\n1 1 1\n2 2 2\n3 3 3\n4 4 4\n").unwrap();
    assert_refused(&dir, "line.xyz", "one line", &[]);
    fs::write(dir.join("line.obj"), "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n").unwrap();
    assert_refused(&dir, "line.obj", "one line", &[]);
}

/// The flat and thin models of `tests/files/flat/`, with whether each is flat (all its points on
/// one plane) and whether it bounds a volume.
const FLAT_FILES: [(&str, bool, bool); 5] = [
    ("square.obj", true, false),
    ("disk.obj", true, false),
    ("triangle.obj", true, false),
    ("cloth.obj", false, false),
    ("sheet.obj", false, true),
];

fn flat_file(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/files/flat")
        .join(name)
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&fs::read(path).unwrap()).unwrap()
}

#[test]
fn flat_and_thin_models_get_a_verified_slab_cage_with_room_on_both_sides() {
    let dir = scratch("flat");
    for (name, flat, bounds_volume) in FLAT_FILES {
        let model = flat_file(name);
        let m = model.to_str().unwrap();
        let out = run(
            &dir,
            &["generate", m, "-o", "cage.obj", "--report", "r.json", "-q"],
        );
        assert_eq!(
            out.status.code(),
            Some(0),
            "{name}: {:?}",
            error_lines(&out)
        );
        // The cage as written: closed, manifold, no self-intersection, the model strictly
        // inside and not touched, checked again here.
        let (cage, mesh) = (
            read_mesh(&dir.join("cage.obj")).unwrap(),
            read_mesh(&model).unwrap(),
        );
        let v = verify(&cage, &mesh).unwrap();
        assert!(v.passed(), "{name}: {:?}", v.failures());
        let report = json(&dir.join("r.json"));
        let metrics = &report["metrics"];
        let slab = &metrics["slab"];
        assert_eq!(slab["flat"].as_bool(), Some(flat), "{name}: {slab}");
        // At least the tightening's floor (0.01 of the diagonal) from the model, on both sides
        // and around it: faces included.
        let floor = 0.01 * report["info"]["initial_box_diagonal"].as_f64().unwrap();
        for key in ["below", "above", "clearance"] {
            let room = slab[key].as_f64().unwrap();
            assert!(
                room >= floor,
                "{name}: {key} {room} under the floor {floor}"
            );
        }
        let thickness = slab["thickness"].as_f64().unwrap();
        assert!(
            thickness >= 2.0 * floor + slab["model_thickness"].as_f64().unwrap(),
            "{name}"
        );
        // A slab, not a block: under a tenth of the model's length.
        assert!(
            thickness < 0.1 * report["info"]["initial_box_diagonal"].as_f64().unwrap(),
            "{name}: {thickness}"
        );
        assert!(
            metrics["cage_vertices"].as_u64().unwrap() <= 16,
            "{name}: {metrics}"
        );
        let reason = metrics["volume_ratio_reason"].as_str();
        if bounds_volume {
            assert!(metrics["volume_ratio"].as_f64().unwrap() > 1.0, "{name}");
            assert_eq!(reason, None, "{name}");
        } else {
            assert!(metrics["volume_ratio"].is_null(), "{name}");
            let reason = reason.unwrap_or_else(|| panic!("{name}: no reason"));
            let why = if flat { "flat" } else { "thin sheet" };
            assert!(reason.contains(why), "{name}: {reason}");
        }
        // `check` judges the cage as generate did: the same figures.
        let out = run(&dir, &["check", m, "cage.obj", "--report", "c.json", "-q"]);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{name}: {:?}",
            error_lines(&out)
        );
        let checked = json(&dir.join("c.json"));
        assert_eq!(checked["metrics"]["slab"], *slab, "{name}");
        assert_eq!(
            checked["metrics"]["volume_ratio_reason"],
            metrics["volume_ratio_reason"]
        );
    }
}

#[test]
fn a_flat_model_with_a_narrow_waist_is_cut_at_the_waist() {
    // Two squares joined by a strip a tenth as wide, all on one plane: the slicing rule cuts
    // the strip, as it cuts a dumbbell's neck (the two boxes may then be merged, as a
    // dumbbell's may).
    let dir = scratch("flat-waist");
    let mut obj = String::new();
    let quads: [[f64; 4]; 3] = [
        [0.0, 0.0, 1.0, 1.0],
        [1.0, 0.45, 2.0, 0.55],
        [2.0, 0.0, 3.0, 1.0],
    ];
    for (q, [x0, y0, x1, y1]) in quads.iter().enumerate() {
        obj += &format!("v {x0} {y0} 0\nv {x1} {y0} 0\nv {x1} {y1} 0\nv {x0} {y1} 0\n");
        let b = 4 * q + 1;
        obj += &format!("f {} {} {}\nf {} {} {}\n", b, b + 1, b + 2, b, b + 2, b + 3);
    }
    fs::write(dir.join("waist.obj"), obj).unwrap();
    let out = run(
        &dir,
        &[
            "generate",
            "waist.obj",
            "-o",
            "cage.obj",
            "--report",
            "r.json",
            "-q",
        ],
    );
    assert_eq!(out.status.code(), Some(0), "{:?}", error_lines(&out));
    let report = json(&dir.join("r.json"));
    assert!(report["passed"].as_bool().unwrap());
    assert!(
        report["metrics"]["obbs"].as_u64().unwrap() >= 2,
        "{}",
        report["metrics"]
    );
    let cage = read_mesh(&dir.join("cage.obj")).unwrap();
    let v = verify(&cage, &read_mesh(&dir.join("waist.obj")).unwrap()).unwrap();
    assert!(v.passed(), "{:?}", v.failures());
}

#[test]
fn a_grid_over_the_cap_is_refused() {
    let dir = scratch("cap");
    fs::copy(repo_model("tsttorusmodel.off"), dir.join("torus.off")).unwrap();
    assert_refused(&dir, "torus.off", "over the cap", &["--resolution", "2000"]);
    assert_refused(
        &dir,
        "torus.off",
        "over the cap",
        &["--voxel-size", "min-vertex-distance", "--max-cells", "1000"],
    );
}

#[test]
fn bad_parameters_are_refused() {
    let dir = scratch("params");
    fs::copy(repo_model("tsttorusmodel.off"), dir.join("torus.off")).unwrap();
    assert_refused(&dir, "torus.off", "eta", &["--eta", "1.5"]);
    assert_refused(
        &dir,
        "torus.off",
        "merge area ratio",
        &["--merge-area-ratio", "0"],
    );
    assert_refused(&dir, "torus.off", "needle ratio", &["--needle-ratio", "2"]);
    assert_refused(&dir, "torus.off", "voxel size", &["--voxel-size=-1"]);
    assert_refused(&dir, "torus.off", "vertex budget", &["--max-vertices", "3"]);
    assert_refused(
        &dir,
        "torus.off",
        "drop --no-tighten",
        &["--min-vertices", "10", "--no-tighten"],
    );
}

/// The number after `"key": ` in a JSON report.
fn json_number(json: &str, key: &str) -> f64 {
    let at = json.find(&format!("\"{key}\": ")).expect(key) + key.len() + 4;
    let end = json[at..].find([',', '\n']).unwrap() + at;
    json[at..end].trim().parse().unwrap()
}

/// Runs `generate model -o c.obj --json -q extra...` in `dir`, which must succeed with a
/// verified cage, and returns the JSON report.
fn generate_json(dir: &Path, model: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "generate",
        model.to_str().unwrap(),
        "-o",
        "c.obj",
        "--json",
        "-q",
    ];
    args.extend_from_slice(extra);
    let out = run(dir, &args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(json.contains("\"passed\": true"), "{json}");
    json
}

#[test]
fn rebalancing_keeps_the_count_and_brings_the_farthest_vertex_nearer() {
    let dir = scratch("rebalance");
    let model = repo_model("eight.off");
    let metrics = |extra: &[&str]| {
        let json = generate_json(&dir, &model, extra);
        (
            json_number(&json, "cage_vertices"),
            json_number(&json, "scaled_distance_max"),
        )
    };
    // The rebalancing runs in place of the shrink flow.
    let (v_off, max_off) = metrics(&["--no-shrink", "--no-rebalance"]);
    let (v_on, max_on) = metrics(&["--no-shrink"]);
    assert_eq!(v_on, v_off);
    assert!(max_on < 0.9 * max_off, "max distance {max_off} -> {max_on}");
}

#[test]
fn the_tightening_keeps_the_clearance_asked_for() {
    // By default the tightening takes a vertex of this eight to 0.037 from the model (its
    // floor is 1% of the diagonal); asked for a clearance of 0.05, it stops there and the cage
    // passes without a repair.
    let dir = scratch("clearance");
    let args = [
        "--eta",
        "0.5",
        "--varsigma",
        "0.2",
        "--repair-attempts",
        "0",
    ];
    let json = generate_json(&dir, &repo_model("eight.off"), &args);
    let nearest =
        json_number(&json, "scaled_distance_min") * json_number(&json, "initial_box_diagonal");
    assert!(nearest < 0.045, "{json}");
    let json = generate_json(
        &dir,
        &repo_model("eight.off"),
        &[&args[..], &["--min-clearance", "0.05"]].concat(),
    );
    assert_eq!(json_number(&json, "repairs"), 0.0, "{json}");
}

#[test]
fn the_hausdorff_distance_is_reported_when_asked_for() {
    let dir = scratch("hausdorff");
    let model = repo_model("eight.off");
    let json = generate_json(&dir, &model, &[]);
    assert!(json.contains("\"cage_to_model\": null"), "{json}");
    let json = generate_json(&dir, &model, &["--hausdorff"]);
    let (vertices, faces) = (
        json_number(&json, "scaled_distance_max"),
        json_number(&json, "cage_to_model"),
    );
    // The cage vertices are among the samples of the cage surface.
    assert!(faces >= vertices - 1e-12, "{faces} < {vertices}");
    let back = json_number(&json, "model_to_cage");
    assert!(back > 0.0 && back < 0.5, "{json}");
    let metrics = &json[json.find("\"metrics\"").unwrap()..];
    assert_eq!(json_number(metrics, "hausdorff"), faces.max(back));
}

#[test]
fn a_vertex_budget_gives_a_smaller_verified_cage() {
    let dir = scratch("budget");
    let model = repo_model("homer.off");
    let homer = read_mesh(&model).unwrap();
    let count = |args: &[&str]| {
        let json = generate_json(&dir, &model, args);
        let cage = read_mesh(&dir.join("c.obj")).unwrap();
        assert!(verify(&cage, &homer).unwrap().passed());
        (cage.positions().len(), json)
    };
    let (free, _) = count(&[]);
    let (budget, json) = count(&["--max-vertices", "30"]);
    assert!(free > 30, "the default Homer cage has only {free} vertices");
    assert_eq!(budget, 30, "{json}");
    assert!(json.contains("\"max_vertices\": 30"), "{json}");
}

#[test]
fn the_input_is_never_the_output() {
    let dir = scratch("overwrite");
    fs::copy(repo_model("tsttorusmodel.off"), dir.join("torus.obj")).unwrap();
    let before = fs::read(dir.join("torus.obj")).unwrap();
    let out = run(&dir, &["generate", "torus.obj", "-o", "torus.obj"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("overwrite the input"));
    assert_eq!(fs::read(dir.join("torus.obj")).unwrap(), before);
}

/// The PNG signature, and the width and height from the IHDR chunk that must follow it.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR", "the first chunk is not IHDR");
    let word = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    (word(16), word(20))
}

#[test]
fn a_preview_is_written_beside_the_cage() {
    let dir = scratch("preview");
    let model = repo_model("eight.off");
    let m = model.to_str().unwrap();
    let out = run(
        &dir,
        &["generate", m, "-o", "eight.obj", "--preview", "eight.png"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stages = String::from_utf8_lossy(&out.stderr);
    assert!(
        stages.lines().any(|l| l.starts_with("preview")),
        "no preview line in:\n{stages}"
    );
    let png = fs::read(dir.join("eight.png")).unwrap();
    assert_eq!(png_size(&png), (1200, 450));
    assert_eq!(files_in(&dir), ["eight.obj", "eight.png"], "stray files");

    // Deterministic, and the size flags reach the picture.
    let out = run(
        &dir,
        &[
            "generate",
            m,
            "-o",
            "again.obj",
            "-q",
            "--preview",
            "again.png",
        ],
    );
    assert!(out.status.success());
    assert_eq!(
        fs::read(dir.join("again.png")).unwrap(),
        png,
        "two runs drew differently"
    );
    let out = run(
        &dir,
        &[
            "generate",
            m,
            "-o",
            "small.obj",
            "-q",
            "--preview",
            "small.png",
            "--preview-width",
            "600",
            "--preview-height",
            "200",
            "--preview-views",
            "front,top",
        ],
    );
    assert!(out.status.success());
    let small = fs::read(dir.join("small.png")).unwrap();
    assert_eq!(png_size(&small), (600, 200));
}

#[test]
fn a_bad_preview_is_refused_before_any_work() {
    let dir = scratch("preview-bad");
    fs::copy(repo_model("eight.off"), dir.join("eight.off")).unwrap();
    for (extra, problem) in [
        (
            &["--preview", "eight.jpg"][..],
            "eight.jpg: the preview is a PNG image",
        ),
        (&["--preview", "eight"][..], "name it FILE.png"),
        (
            &["--preview", "p.png", "--preview-width", "0"][..],
            "preview width = 0",
        ),
    ] {
        let out = run(
            &dir,
            &[&["generate", "eight.off", "-o", "c.obj"][..], extra].concat(),
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {stderr}");
        assert_eq!(
            stderr.lines().count(),
            1,
            "{extra:?}: not one line: {stderr}"
        );
        assert!(stderr.contains(problem), "{extra:?}: {stderr}");
        assert_eq!(
            files_in(&dir),
            ["eight.off"],
            "{extra:?}: a file was written"
        );
    }
    // The preview may not overwrite the input, even an input named .png.
    fs::copy(repo_model("eight.off"), dir.join("model.png")).unwrap();
    let before = fs::read(dir.join("model.png")).unwrap();
    let out = run(
        &dir,
        &[
            "generate",
            "model.png",
            "-o",
            "c.obj",
            "--preview",
            "model.png",
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("overwrite the input"));
    assert_eq!(fs::read(dir.join("model.png")).unwrap(), before);
    assert_eq!(files_in(&dir), ["eight.off", "model.png"]);
}

#[test]
fn a_failed_cage_gets_no_preview_unless_it_is_kept() {
    // No cage of Homer (diagonal about 1.4) keeps every vertex 0.5 away from the model.
    let dir = scratch("preview-failed");
    let model = repo_model("homer.off");
    let args = [
        "generate",
        model.to_str().unwrap(),
        "-o",
        "h.obj",
        "--preview",
        "h.png",
        "--min-clearance",
        "0.5",
        "-q",
    ];
    let out = run(&dir, &args);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(files_in(&dir).is_empty(), "written: {:?}", files_in(&dir));
    // It failed only for the clearance, and the one line says what may pass.
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("closer than the required clearance") && stderr.contains("--enlarge"),
        "{stderr}"
    );
    let out = run(&dir, &[&args[..], &["--keep-failed"]].concat());
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(files_in(&dir), ["h.FAILED.obj", "h.FAILED.png"]);
    png_size(&fs::read(dir.join("h.FAILED.png")).unwrap());
    // The report of a failed cage says why, on stdout and in the file.
    fs::remove_dir_all(&dir).unwrap();
    fs::create_dir_all(&dir).unwrap();
    let out = run(
        &dir,
        &[&args[..], &["--json", "--report", "r.json"]].concat(),
    );
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(files_in(&dir), ["r.json"]);
    let json = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(
        fs::read_to_string(dir.join("r.json")).unwrap(),
        json.trim_end()
    );
    assert!(json.contains("\"passed\": false"), "{json}");
    assert!(json.contains("\"output\": null"), "{json}");
    assert!(json.contains("clearance"), "{json}");
}

#[test]
fn levels_write_one_verified_cage_per_level() {
    let dir = scratch("levels");
    let model = repo_model("eight.off");
    let out = run(
        &dir,
        &[
            "generate",
            model.to_str().unwrap(),
            "-o",
            "eight.off",
            "--levels",
            "0.75,0.3:0.8,0.6",
            "--report",
            "r.json",
            "--obbs",
            "b.json",
        ],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert_eq!(
        files_in(&dir),
        [
            "b.level0.json",
            "b.level1.json",
            "eight.level0.off",
            "eight.level1.off",
            "r.json"
        ]
    );
    let input = read_mesh(&model).unwrap();
    let report: serde_json::Value =
        serde_json::from_slice(&fs::read(dir.join("r.json")).unwrap()).unwrap();
    let levels = report["levels"].as_array().unwrap();
    assert_eq!(levels.len(), 2);
    for (k, (eta, varsigma)) in [(0.75, 0.3), (0.8, 0.6)].into_iter().enumerate() {
        let name = format!("eight.level{k}.off");
        assert!(
            stderr
                .lines()
                .any(|l| l.starts_with("wrote") && l.contains(&name)),
            "no wrote line for {name}:\n{stderr}"
        );
        let cage = read_mesh(&dir.join(&name)).unwrap();
        let v = verify(&cage, &input).unwrap();
        assert!(v.passed(), "{name} fails: {:?}", v.failures());
        let entry = &levels[k];
        assert_eq!(entry["output"], name.as_str());
        assert_eq!(entry["passed"], true);
        assert_eq!(entry["params"]["tree"]["eta"], eta);
        assert_eq!(entry["params"]["tree"]["varsigma"], varsigma);
        assert_eq!(
            entry["metrics"]["cage_vertices"].as_u64(),
            Some(cage.positions().len() as u64)
        );
        assert_eq!(
            entry["timings"]["voxelize"], report["voxelize_seconds"],
            "level {k} reports another voxelization"
        );
        let boxes: serde_json::Value =
            serde_json::from_slice(&fs::read(dir.join(format!("b.level{k}.json"))).unwrap())
                .unwrap();
        assert_eq!(
            boxes["boxes"].as_array().unwrap().len() as u64,
            entry["metrics"]["obbs"].as_u64().unwrap()
        );
    }
    assert_eq!(
        stderr.lines().filter(|l| l.starts_with("voxelize")).count(),
        1,
        "one voxelization:\n{stderr}"
    );
}

#[test]
fn bad_levels_are_refused() {
    let dir = scratch("bad-levels");
    fs::copy(repo_model("tsttorusmodel.off"), dir.join("torus.off")).unwrap();
    for spec in [
        "",
        "0.75",
        "0.75,0.3:",
        "0.75,0.3,0.2",
        "a,0.3",
        "0.75,0.3:0.8,x",
        "1.5,0.3",
        "0.75,0",
        "0.75,0.3:0.8,-1",
        "nan,0.5",
    ] {
        let before = files_in(&dir);
        let out = run(
            &dir,
            &[
                "generate",
                "torus.off",
                "-o",
                "out.obj",
                "--report",
                "r.json",
                "--levels",
                spec,
            ],
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{spec:?}: {stderr}");
        let lines: Vec<&str> = stderr.lines().collect();
        assert_eq!(lines.len(), 1, "{spec:?}: not one line: {stderr}");
        assert!(
            lines[0].starts_with("obbcage: error: --levels"),
            "{spec:?}: {}",
            lines[0]
        );
        assert_eq!(files_in(&dir), before, "{spec:?}: a file was written");
    }
    for flag in ["--eta", "--varsigma"] {
        let out = run(
            &dir,
            &[
                "generate",
                "torus.off",
                "-o",
                "out.obj",
                "--levels",
                "0.75,0.3:0.8,0.6",
                flag,
                "0.5",
            ],
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flag}: {stderr}");
        assert!(stderr.contains("cannot be used with"), "{flag}: {stderr}");
        assert_eq!(files_in(&dir), ["torus.off"], "{flag}: a file was written");
    }
}

#[test]
fn levels_follow_the_default_name_and_print_one_json_document() {
    let dir = scratch("levels-json");
    let out = run(
        &dir,
        &[
            "generate",
            repo_model("eight.off").to_str().unwrap(),
            "--levels",
            "0.75,0.3:0.8,0.6",
            "--json",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        files_in(&dir),
        ["eight.cage.level0.obj", "eight.cage.level1.obj"]
    );
    let report: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("--json prints one report");
    assert_eq!(report["levels"].as_array().unwrap().len(), 2);
    assert_eq!(report["levels"][1]["output"], "eight.cage.level1.obj");
    assert!(out.stderr.is_empty(), "--json keeps the terminal quiet");
}

#[test]
fn a_failed_level_gets_no_file_but_the_others_do() {
    // The eight's coarse level keeps 0.037 from the model, its fine level only 0.012: with a
    // clearance of 0.02 and no repair, level 1 fails and level 0 is still written.
    let dir = scratch("levels-failed");
    let model = repo_model("eight.off");
    let args = [
        "generate",
        model.to_str().unwrap(),
        "-o",
        "e.obj",
        "--levels",
        "0.5,0.2:0.8,0.6",
        "--min-clearance",
        "0.02",
        "--repair-attempts",
        "0",
        "-q",
    ];
    let out = run(&dir, &args);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("level 1") && stderr.contains("clearance"),
        "{stderr}"
    );
    assert_eq!(files_in(&dir), ["e.level0.obj"]);
    let out = run(&dir, &[&args[..], &["--keep-failed"]].concat());
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(files_in(&dir), ["e.level0.obj", "e.level1.FAILED.obj"]);
}

#[test]
fn every_flag_reaches_the_reports_params() {
    // The report holds the library's parameter structs as they are: a flag of each stage,
    // changed from its default, shows there under its stage, nothing copied by hand.
    let dir = scratch("params-report");
    let model = repo_model("eight.off");
    let json = generate_json(
        &dir,
        &model,
        &[
            "--resolution",
            "40",
            "--min-stop-fill",
            "0.1",
            "--merge-area-ratio",
            "0.7",
            "--merge-min-angle",
            "130",
            "--cap-angle",
            "150",
            "--needle-ratio",
            "0.25",
            "--max-valence",
            "9",
            "--flip-angle",
            "25",
            "--short-edge",
            "0.05",
            "--tighten-gap",
            "0.02",
            "--repair-growth",
            "0.02",
            "--filler-pad",
            "0.75",
        ],
    );
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    let p = &report["params"];
    for (stage, key, value) in [
        ("tree", "min_stop_fill", 0.1),
        ("merge", "area_ratio", 0.7),
        ("merge", "min_angle_deg", 130.0),
        ("improve", "cap_angle_deg", 150.0),
        ("improve", "needle_ratio", 0.25),
        ("improve", "max_valence", 9.0),
        ("improve", "flip_angle_deg", 25.0),
        ("improve", "short_edge_of_diagonal", 0.05),
        ("improve", "tighten_gap_of_diagonal", 0.02),
        ("repair", "growth", 0.02),
        ("handles", "pad_voxels", 0.75),
    ] {
        assert_eq!(p[stage][key].as_f64(), Some(value), "params.{stage}.{key}");
    }
    assert_eq!(p["voxel"]["size"]["resolution"].as_u64(), Some(40));
    // The keys scripts read stay where they were.
    for key in ["metrics", "verification", "passed", "failures"] {
        assert!(!report[key].is_null(), "{key} missing");
    }
    // The genus of the cage and of the model (genus 2), and what the handle filling found.
    assert_eq!(report["metrics"]["model_genus"].as_u64(), Some(2));
    let cage_genus = report["metrics"]["cage_genus"].as_u64().unwrap();
    assert!(cage_genus <= 2, "cage genus {cage_genus}");
    assert_eq!(report["info"]["handles"]["allowed_genus"].as_u64(), Some(2));
}

#[test]
fn the_valence_stage_line_follows_max_valence() {
    let dir = scratch("valence-line");
    let model = repo_model("eight.off");
    let out = run(
        &dir,
        &[
            "generate",
            model.to_str().unwrap(),
            "-o",
            "c.obj",
            "--max-valence",
            "7",
        ],
    );
    assert!(out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    let line = stderr
        .lines()
        .find(|l| l.starts_with("improve"))
        .expect("an improve line");
    assert!(line.contains("valence>7 "), "{line}");
}

#[test]
fn the_paper_profile_drops_our_additions_and_flags_still_override_it() {
    let dir = scratch("profile");
    let model = repo_model("eight.off");
    let report = |extra: &[&str]| -> serde_json::Value {
        serde_json::from_str(&generate_json(&dir, &model, extra)).unwrap()
    };
    let ours = report(&[]);
    assert_eq!(ours["params"]["profile"], "ours");
    assert_eq!(ours["params"]["voxel"]["size"]["resolution"], 48);
    let tightening = &ours["params"]["improve"]["tightening"];
    assert_eq!(
        tightening["shrink"]["baseline_rebalance"], true,
        "{tightening}"
    );

    let paper = report(&["--profile", "paper"]);
    let p = &paper["params"];
    assert_eq!(p["profile"], "paper");
    assert_eq!(p["voxel"]["size"], "min_vertex_distance");
    assert_eq!(p["tree"]["min_stop_fill"], 0.0);
    assert_eq!(p["improve"]["short_edge_of_diagonal"], 0.0);
    assert_eq!(p["improve"]["tightening"], "off");
    // The paper's thresholds are the same in both profiles.
    for (stage, key) in [
        ("tree", "eta"),
        ("tree", "varsigma"),
        ("merge", "area_ratio"),
    ] {
        assert_eq!(p[stage][key], ours["params"][stage][key], "{stage}.{key}");
    }
    // What ran differs: the paper's voxel size, and no tightening move.
    assert_ne!(paper["info"]["voxel_size"], ours["info"]["voxel_size"]);
    assert_eq!(paper["info"]["improve"]["moves"], 0);
    assert!(ours["info"]["improve"]["moves"].as_u64().unwrap() > 0);
    assert_eq!(p["tree"]["jump"], "nearest_maximum");
    assert_eq!(p["voxel"]["over_cap"], "coarsen");

    // A flag given on the command line wins over the profile, whichever it is.
    let mixed = report(&["--profile", "paper", "--resolution", "40", "--eta", "0.8"]);
    assert_eq!(mixed["params"]["profile"], "paper");
    assert_eq!(mixed["params"]["voxel"]["size"]["resolution"], 40);
    assert_eq!(mixed["params"]["tree"]["eta"], 0.8);
    assert_eq!(mixed["params"]["improve"]["tightening"], "off");
    // The tightening flags turn parts of the profile's moves off, in any order.
    let moves = report(&["--no-rebalance", "--no-shrink"]);
    assert_eq!(
        moves["params"]["improve"]["tightening"]["moves"]["rebalance"],
        false
    );
    let rounds = report(&["--shrink-rounds", "1", "--quality-angle", "10"]);
    let shrink = &rounds["params"]["improve"]["tightening"]["shrink"];
    assert_eq!(
        (&shrink["rounds"], &shrink["quality_angle_deg"]),
        (&1.into(), &10.0.into())
    );
}

#[test]
fn the_paper_profile_reads_merging_caps_and_needles_the_papers_way() {
    let dir = scratch("paper-readings");
    let json = generate_json(&dir, &repo_model("eight.off"), &["--profile", "paper"]);
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    let p = &report["params"];
    assert_eq!(p["merge"]["test"], "paper");
    assert_eq!(p["improve"]["cap_removal"], "paper_split_needles");
    assert_eq!(p["improve"]["needle_test"], "paper_purpose");
    assert_eq!(p["improve"]["needle_sweeps"], "until_none_collapses");
    assert_eq!(p["improve"]["passes"], 1);
    assert_eq!(p["improve"]["final_cap_sweep"], false);
    assert_eq!(report["passed"], true, "{json}");
    assert_eq!(report["verification"]["cage_model_pairs"], 0, "{json}");
    assert_eq!(
        report["verification"]["self_intersecting_pairs"], 0,
        "{json}"
    );
    let merge = &report["info"]["merge"];
    assert!(merge["rejected_model"].is_u64(), "{merge}");
    assert!(merge["rejected_other_obbs"].is_u64(), "{merge}");
    assert_eq!(merge["rejected_uncovered"], 0, "{merge}");
    assert_eq!(merge["rejected_overlap"], 0, "{merge}");

    let ours: serde_json::Value =
        serde_json::from_str(&generate_json(&dir, &repo_model("eight.off"), &[])).unwrap();
    let o = &ours["params"];
    assert_eq!(o["merge"]["test"], "ours");
    assert_eq!(o["improve"]["cap_removal"], "ours");
    assert_eq!(o["improve"]["needle_test"], "guard");
    assert_eq!(o["improve"]["needle_sweeps"], "passes");
    assert_eq!(o["improve"]["final_cap_sweep"], true);

    // Each reading of the paper's cap and needle steps can be asked for by name.
    let strict: serde_json::Value = serde_json::from_str(&generate_json(
        &dir,
        &repo_model("eight.off"),
        &[
            "--profile",
            "paper",
            "--cap-removal",
            "paper-split",
            "--needle-test",
            "paper-no-fold",
            "--needle-sweeps",
            "passes",
        ],
    ))
    .unwrap();
    let s = &strict["params"]["improve"];
    assert_eq!(s["cap_removal"], "paper_split");
    assert_eq!(s["needle_test"], "paper_no_fold");
    assert_eq!(s["needle_sweeps"], "passes");
    assert_eq!(strict["passed"], true);
}

#[test]
fn the_voxel_method_writes_a_verified_voxel_cage() {
    let dir = scratch("voxel-method");
    let model = repo_model("eight.off");
    let json = generate_json(&dir, &model, &["--method", "voxel", "--resolution", "16"]);
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(report["method"], "voxel");
    assert_eq!(report["passed"], true);
    let cage = read_mesh(&dir.join("c.obj")).unwrap();
    assert_eq!(
        report["metrics"]["cage_vertices"].as_u64(),
        Some(cage.positions().len() as u64)
    );
    assert!(verify(&cage, &read_mesh(&model).unwrap()).unwrap().passed());
    // Finer voxels follow the model more closely.
    let fine = generate_json(&dir, &model, &["--method", "voxel", "--resolution", "32"]);
    let fine: serde_json::Value = serde_json::from_str(&fine).unwrap();
    let max = |r: &serde_json::Value| r["metrics"]["scaled_distance_max"].as_f64().unwrap();
    assert!(
        max(&fine) < max(&report),
        "{} vs {}",
        max(&fine),
        max(&report)
    );
}

#[test]
fn the_voxel_method_refuses_what_it_cannot_make() {
    let dir = scratch("voxel-conflict");
    fs::copy(repo_model("eight.off"), dir.join("eight.off")).unwrap();
    assert_refused(
        &dir,
        "eight.off",
        "--method voxel",
        &["--method", "voxel", "--levels", "0.75,0.3:0.8,0.6"],
    );
}

/// The leaf ids (`boxes[].id`) of an `--obbs FILE.json`.
fn leaf_ids(obbs_json: &Path) -> Vec<u64> {
    let obbs: serde_json::Value = serde_json::from_slice(&fs::read(obbs_json).unwrap()).unwrap();
    obbs["boxes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["id"].as_u64().unwrap())
        .collect()
}

#[test]
fn refining_a_leaf_from_the_boxes_file_gives_a_verified_cage_with_more_boxes() {
    // Fig. 18: the teapot's cage, then the same with one box of its first run sliced further.
    let dir = scratch("refine");
    let model = repo_model("teapot.obj");
    let first = generate_json(&dir, &model, &["--obbs", "before.json"]);
    let before = leaf_ids(&dir.join("before.json"));
    let id = before[before.len() - 1].to_string();
    let json = generate_json(&dir, &model, &["--obbs", "after.json", "--refine-obb", &id]);
    let after = leaf_ids(&dir.join("after.json"));
    assert!(after.len() > before.len(), "{before:?} -> {after:?}");
    assert!(!after.contains(&before[before.len() - 1]), "{after:?}");
    for kept in &before[..before.len() - 1] {
        assert!(after.contains(kept), "leaf {kept} lost: {after:?}");
    }
    assert!(json_number(&json, "obbs") > json_number(&first, "obbs"));
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    let refined = &report["info"]["refinement"]["refined"][0];
    assert_eq!(refined["id"].to_string(), id, "{json}");
    assert_eq!(report["params"]["refine"]["depth"].as_u64(), Some(1));
    assert!(
        first.find("\"refinement\"").is_none(),
        "a run without refinement reports none"
    );
    // The stage line says what was refined.
    let out = run(
        &dir,
        &[
            "generate",
            model.to_str().unwrap(),
            "-o",
            "c.obj",
            "--refine-obb",
            &id,
        ],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let line = stderr
        .lines()
        .find(|l| l.starts_with("refine "))
        .expect(&stderr);
    assert!(line.contains(&format!("{id} -> ")), "{line}");
}

#[test]
fn a_region_refines_the_leaves_whose_centres_it_holds() {
    let dir = scratch("refine-region");
    let model = repo_model("teapot.obj");
    generate_json(&dir, &model, &["--obbs", "before.json"]);
    let obbs: serde_json::Value =
        serde_json::from_slice(&fs::read(dir.join("before.json")).unwrap()).unwrap();
    let leaf = &obbs["boxes"][0];
    let c: Vec<f64> = (0..3)
        .map(|k| leaf["center"][k].as_f64().unwrap())
        .collect();
    let region = format!(
        "{},{},{},{},{},{}",
        c[0] - 1e-3,
        c[1] - 1e-3,
        c[2] - 1e-3,
        c[0] + 1e-3,
        c[1] + 1e-3,
        c[2] + 1e-3
    );
    let json = generate_json(&dir, &model, &["--refine-region", &region]);
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    let r = &report["info"]["refinement"];
    let chosen = r["refined"].as_array().unwrap().len() + r["refused"].as_array().unwrap().len();
    assert_eq!(chosen, 1, "{r}");
    assert_eq!(r["refined"][0]["id"], leaf["id"], "{r}");
}

#[test]
fn bad_refinements_are_refused() {
    let dir = scratch("refine-bad");
    fs::copy(repo_model("teapot.obj"), dir.join("teapot.obj")).unwrap();
    // An id that is no leaf (the root never is) and a region without a leaf: the message
    // lists the leaves' ids. Refinement refines one tree: not with levels, nor voxels.
    for (problem, flags) in [
        ("the leaves' ids", &["--refine-obb", "0"][..]),
        (
            "no leaf's centre lies in the region",
            &["--refine-region", "100,100,100,101,101,101"][..],
        ),
        (
            "drop --levels",
            &["--refine-obb", "3", "--levels", "0.75,0.3:0.8,0.6"][..],
        ),
        (
            "drop --levels and --method voxel",
            &["--refine-obb", "3", "--method", "voxel"][..],
        ),
    ] {
        assert_refused(&dir, "teapot.obj", problem, flags);
    }
    // Parse errors name the flag on one line, before the model is read.
    for (flags, problem) in [
        (&["--refine-obb", "x"][..], "--refine-obb \"x\""),
        (&["--refine-region", "1,2,3"][..], "six numbers"),
        (
            &["--refine-region", "1,1,1,0,0,0"][..],
            "invalid refinement region",
        ),
        (
            &["--refine-obb", "3", "--refine-depth", "0"][..],
            "refine depth",
        ),
        (&["--refine-depth", "2"][..], "needs --refine-obb"),
    ] {
        let mut args = vec!["generate", "teapot.obj", "-o", "out.obj"];
        args.extend_from_slice(flags);
        let out = run(&dir, &args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {stderr}");
        let lines: Vec<&str> = stderr.lines().collect();
        assert_eq!(lines.len(), 1, "{flags:?}: {stderr}");
        assert!(
            lines[0].starts_with("obbcage: error: "),
            "{flags:?}: {stderr}"
        );
        assert!(lines[0].contains(problem), "{flags:?}: {stderr}");
        assert_eq!(
            files_in(&dir),
            ["teapot.obj"],
            "{flags:?}: a file was written"
        );
    }
}

#[test]
fn generate_short_help_shows_the_everyday_flags_in_groups_and_long_help_every_flag() {
    let help = |flag: &str| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_obbcage"))
            .args(["generate", flag])
            .output()
            .expect("obbcage runs");
        assert_eq!(out.status.code(), Some(0));
        String::from_utf8(out.stdout).expect("UTF-8")
    };
    let (short, long) = (help("-h"), help("--help"));
    assert!(short.lines().count() <= 50, "{short}");
    let headings = [
        "Output:",
        "Size and budget:",
        "Quality:",
        "Paper:",
        "Advanced:",
    ];
    let at = |text: &str, heading: &str| text.lines().position(|l| l == heading);
    let places: Vec<Option<usize>> = headings.iter().map(|h| at(&short, h)).collect();
    assert!(places.iter().all(Option::is_some), "{short}");
    assert!(places.windows(2).all(|w| w[0] < w[1]), "{short}");
    assert_eq!(
        short.lines().last(),
        Some("--help lists all flags, with what each does and why.")
    );
    // The long help has every flag of the short one, and those the short one leaves out.
    let flags = |text: &str| -> Vec<String> {
        text.split_whitespace()
            .filter(|w| w.starts_with("--") && w.len() > 2)
            .map(|w| w.trim_end_matches([',', '.']).to_string())
            .collect()
    };
    for flag in flags(&short) {
        assert!(long.contains(&flag), "{flag} is in -h but not in --help");
    }
    for hidden in [
        "--repair-growth",
        "--needle-test",
        "--keep-failed",
        "--preview-views",
    ] {
        assert!(!short.contains(hidden) && long.contains(hidden), "{hidden}");
    }
}

#[test]
fn the_first_ctrl_c_stops_the_run_and_writes_nothing() {
    let s = scratch("interrupt");
    let model = repo_model("armadillo.obj");
    let start = std::time::Instant::now();
    let child = std::process::Command::new(BIN)
        .current_dir(&*s)
        .args([
            "generate",
            model.to_str().unwrap(),
            "-o",
            "cage.obj",
            "--report",
            "r.json",
            "--resolution",
            "128",
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // In the union or the improvement, whose C++ loops check the token.
    std::thread::sleep(std::time::Duration::from_millis(1000));
    let sent = std::time::Instant::now();
    let killed = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let out = child.wait_with_output().unwrap();
    let stopped = sent.elapsed().as_secs_f64();
    let lines = error_lines(&out);
    assert_eq!(out.status.code(), Some(130), "{lines:?}");
    assert!(
        lines
            .last()
            .unwrap()
            .ends_with("interrupted; nothing was written"),
        "{lines:?}"
    );
    assert!(files_in(&s).is_empty(), "{:?}", files_in(&s));
    // The wait is the longest step left; the whole run at this resolution takes seconds.
    assert!(
        stopped < 2.0,
        "stopped {stopped:.2} s after the signal ({:.2} s in all)",
        start.elapsed().as_secs_f64()
    );
}

#[test]
fn a_budget_that_cannot_be_met_is_said_and_strict_budget_makes_it_a_failure() {
    let dir = scratch("budget-missed");
    let model = repo_model("tsttorusmodel.off");
    let m = model.to_str().unwrap();
    // A torus needs more than 4 vertices: the budget is missed, the cage still written.
    let args = ["generate", m, "--max-vertices", "4", "--report", "r.json"];
    let out = run(&dir, &[&args[..], &["-o", "c.obj"]].concat());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let got = read_mesh(&dir.join("c.obj")).unwrap().positions().len();
    assert!(got > 4);
    assert!(
        stderr.contains(&format!(
            "obbcage: warning: the cage has {got} vertices, over --max-vertices 4"
        )),
        "{stderr}"
    );
    let report: serde_json::Value =
        serde_json::from_slice(&fs::read(dir.join("r.json")).unwrap()).unwrap();
    let budget = &report["info"]["budget"];
    assert_eq!(budget["max_vertices"], 4, "{budget}");
    assert_eq!(budget["missed"]["requested"], 4, "{budget}");
    assert_eq!(budget["missed"]["got"], got, "{budget}");

    // --strict-budget: exit 1, no cage, the report without an output.
    let out = run(
        &dir,
        &[&args[..], &["-o", "s.obj", "--strict-budget"]].concat(),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("no cage was written"), "{stderr}");
    assert!(!dir.join("s.obj").exists());
    let report: serde_json::Value =
        serde_json::from_slice(&fs::read(dir.join("r.json")).unwrap()).unwrap();
    assert_eq!(report["output"], serde_json::Value::Null);

    // A budget met: no warning, `missed` null.
    let out = run(
        &dir,
        &[
            "generate",
            m,
            "--max-vertices",
            "200",
            "--report",
            "r.json",
            "-o",
            "b.obj",
        ],
    );
    assert!(out.status.success());
    assert!(!String::from_utf8_lossy(&out.stderr).contains("warning"));
    let report: serde_json::Value =
        serde_json::from_slice(&fs::read(dir.join("r.json")).unwrap()).unwrap();
    assert_eq!(report["info"]["budget"]["missed"], serde_json::Value::Null);
    // Without a budget, no `budget` key at all (the report as before).
    let out = run(&dir, &["generate", m, "--report", "r.json", "-o", "n.obj"]);
    assert!(out.status.success());
    let report: serde_json::Value =
        serde_json::from_slice(&fs::read(dir.join("r.json")).unwrap()).unwrap();
    assert!(report["info"].get("budget").is_none());
}

#[test]
fn an_output_that_cannot_be_written_is_refused_before_any_work() {
    let dir = scratch("unwritable");
    fs::copy(repo_model("tsttorusmodel.off"), dir.join("torus.off")).unwrap();
    fs::create_dir(dir.join("folder.obj")).unwrap();
    for (flag, path, why) in [
        ("-o", "missing/c.obj", "the folder missing does not exist"),
        (
            "--report",
            "missing/r.json",
            "the folder missing does not exist",
        ),
        (
            "--obbs",
            "missing/b.json",
            "the folder missing does not exist",
        ),
        (
            "--preview",
            "missing/p.png",
            "the folder missing does not exist",
        ),
        ("-o", "folder.obj", "it is a folder"),
    ] {
        let before = files_in(&dir);
        let mut args = vec!["generate", "torus.off", flag, path];
        if flag != "-o" {
            args.extend(["-o", "c.obj"]);
        }
        let out = run(&dir, &args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flag} {path}: {stderr}");
        assert!(stderr.contains(path) && stderr.contains(why), "{stderr}");
        // Nothing computed: not even the model was read.
        assert!(!stderr.contains("load"), "{stderr}");
        assert_eq!(files_in(&dir), before, "{flag} {path}");
    }
}

#[test]
fn off_and_obj_files_other_readers_take_give_cages() {
    // The reader files of issue 36 (tests/files/readers): read as the formats allow.
    let files = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/files/readers");
    let dir = scratch("lenient");
    for name in ["continuation.obj", "multiline.off", "glued.off"] {
        let input = files.join(name);
        let out = run(
            &dir,
            &["generate", input.to_str().unwrap(), "-o", "c.obj", "-q"],
        );
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let model = read_mesh(&input).unwrap();
        assert!(verify(&read_mesh(&dir.join("c.obj")).unwrap(), &model)
            .unwrap()
            .passed());
    }
}
