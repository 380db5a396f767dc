//! Deformation with the cage on real models and through the binary: the exactness the
//! coordinates promise (rest pose, affine maps for mean value coordinates, similarities for
//! Green coordinates) on our cages and on cages made elsewhere, and the `bind` / `deform`
//! commands as a user meets them.
//!
//! Tier: fast (about 8 s in a release build on two cores).

use glam::{DMat3, DQuat, DVec3};
use obbcage::io::{read_mesh, write_mesh};
use obbcage::wrap::alpha_wrap;
use obbcage::{generate_cage, CageParams, Coordinates, DeformParams, Mesh, Precision, Weights};
use std::fs;
use std::path::Path;
use std::process::Output;

mod common;

use common::{repo_model, run, scratch};

fn model(name: &str) -> Mesh {
    read_mesh(&repo_model(name)).unwrap()
}

fn mapped(mesh: &Mesh, f: impl Fn(DVec3) -> DVec3) -> Mesh {
    mesh.map_positions(|p| f(p.into()).to_array()).unwrap()
}

fn diagonal(mesh: &Mesh) -> f64 {
    let (lo, hi) = mesh.positions().iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p.into()), hi.max(p.into())),
    );
    (hi - lo).length()
}

/// Asserts that `got` is `want` within `tolerance` of `want`'s diagonal, naming the worst vertex.
fn assert_close(what: &str, got: &Mesh, want: &Mesh, tolerance: f64) {
    let scale = diagonal(want);
    let (worst, error) = got
        .positions()
        .iter()
        .zip(want.positions())
        .map(|(p, q)| (DVec3::from(*p) - DVec3::from(*q)).length() / scale)
        .enumerate()
        .fold(
            (0, 0.0),
            |best, (i, e)| if e > best.1 { (i, e) } else { best },
        );
    assert!(
        error <= tolerance,
        "{what}: vertex {worst} is off by {error:e} of the diagonal"
    );
    assert_eq!(got.triangles(), want.triangles(), "{what}: triangles");
}

/// A rotation about an oblique axis, scale 1.3, and a translation.
fn similarity(p: DVec3) -> DVec3 {
    DQuat::from_axis_angle(DVec3::new(1.0, 2.0, -0.5).normalize(), 0.7) * p * 1.3
        + DVec3::new(0.3, -0.2, 0.1)
}

/// A shear, a non-uniform scale and a translation.
fn affine(p: DVec3) -> DVec3 {
    DMat3::from_cols_array(&[1.2, 0.3, -0.1, 0.5, 0.8, 0.2, 0.0, -0.4, 2.0]) * p
        + DVec3::new(0.1, 0.2, 0.3)
}

/// A map of space, applied to a cage and its model alike.
type Map = dyn Fn(DVec3) -> DVec3;

/// The exactness promises of both kinds of coordinates, for `model` in `cage`: the rest
/// pose and a similarity for both, an affine map for mean value coordinates.
fn check_exactness(name: &str, model: &Mesh, cage: &Mesh) {
    let green = Weights::green(model, cage).unwrap();
    let mvc = Weights::mean_value(model, cage).unwrap();
    let rest = |p| p;
    let cases: [(&str, &Weights, &Map); 5] = [
        ("green rest", &green, &rest),
        ("green similarity", &green, &similarity),
        ("mvc rest", &mvc, &rest),
        ("mvc similarity", &mvc, &similarity),
        ("mvc affine", &mvc, &affine),
    ];
    for (what, weights, pose) in cases {
        let posed = weights.apply(&mapped(cage, pose)).unwrap();
        assert_close(
            &format!("{name} {what}"),
            &posed,
            &mapped(model, pose),
            1e-9,
        );
    }
}

#[test]
fn our_cages_give_back_the_model_and_follow_similarities_and_affine_maps() {
    for name in ["homer.off", "horse.off"] {
        let model = model(name);
        let cage = generate_cage(&model, &CageParams::default()).unwrap().mesh;
        check_exactness(name, &model, &cage);
    }
}

#[test]
fn cages_made_elsewhere_too_an_alpha_wrap_and_a_box() {
    let horse = model("horse.off");
    let d = diagonal(&horse);
    let wrap = alpha_wrap(&horse, d / 12.0, d / 50.0).unwrap();
    check_exactness("horse in an alpha wrap", &horse, &wrap);
    let homer = model("homer.off");
    let (lo, hi) = homer.positions().iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p.into()), hi.max(p.into())),
    );
    check_exactness(
        "homer in a box",
        &homer,
        &cuboid(lo - 0.01 * d, hi + 0.01 * d),
    );
}

/// The axis-aligned box from `lo` to `hi`, 12 outward triangles.
fn cuboid(lo: DVec3, hi: DVec3) -> Mesh {
    let positions = (0..8)
        .map(|i: usize| std::array::from_fn(|k| if i >> k & 1 == 1 { hi[k] } else { lo[k] }))
        .collect();
    // Faces -x, +x, -y, +y, -z, +z, each as two triangles counter-clockwise from outside.
    let quads = [
        [0, 4, 6, 2],
        [1, 3, 7, 5],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 2, 3, 1],
        [4, 5, 7, 6],
    ];
    let triangles = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    let mesh = Mesh::new(positions, triangles).unwrap();
    assert!(mesh.signed_volume() > 0.0);
    mesh
}

#[test]
fn points_near_a_cage_face_give_finite_continuous_poses() {
    let homer = model("homer.off");
    let cage = generate_cage(&homer, &CageParams::default()).unwrap().mesh;
    let d = diagonal(&cage);
    // Points under the centre of cage face 0, at depths of 1e-6, 1e-7 and 1e-8 of the diagonal.
    let t = cage.triangles()[0].map(|i| DVec3::from(cage.positions()[i as usize]));
    let centre = (t[0] + t[1] + t[2]) / 3.0;
    let inward = -(t[1] - t[0]).cross(t[2] - t[0]).normalize();
    let depths = [1e-6, 1e-7, 1e-8];
    let points: Vec<[f64; 3]> = depths
        .iter()
        .map(|&k| (centre + inward * k * d).to_array())
        .collect();
    let near = Mesh::new(points, vec![]).unwrap();
    // A pose that is no affine map: each cage vertex moved by its own amount.
    let bent = mapped(&cage, |p| {
        p + DVec3::new((p.y * 3.0).sin(), 0.0, (p.x * 2.0).cos()) * 0.05 * d
    });
    for coordinates in [Coordinates::Green, Coordinates::MeanValue] {
        let params = DeformParams {
            coordinates,
            precision: Precision::F64,
        };
        let w = Weights::bind(&near, &cage, &params).unwrap();
        assert_close(
            &format!("{coordinates:?} at rest"),
            &w.apply(&cage).unwrap(),
            &near,
            1e-9,
        );
        let posed = w.apply(&bent).unwrap();
        let p = posed.positions();
        for k in 1..p.len() {
            let step = (DVec3::from(p[k]) - DVec3::from(p[k - 1])).length() / d;
            assert!(
                step < 1e-5,
                "{coordinates:?}: depth {} to {} moves {step:e}",
                depths[k - 1],
                depths[k]
            );
        }
    }
}

// The binary.

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Homer, its cage and the cage under a similarity, written into `dir`.
fn homer_files(dir: &Path) -> (Mesh, Mesh) {
    let homer = model("homer.off");
    let cage = generate_cage(&homer, &CageParams::default()).unwrap().mesh;
    write_mesh(&dir.join("homer.off"), &homer).unwrap();
    write_mesh(&dir.join("cage.obj"), &cage).unwrap();
    write_mesh(&dir.join("posed.obj"), &mapped(&cage, similarity)).unwrap();
    (homer, cage)
}

/// Runs `line` (arguments split at spaces) in `dir` and checks that it succeeds.
fn run_ok(dir: &Path, line: &str) {
    let out = run(dir, &line.split(' ').collect::<Vec<_>>());
    assert!(out.status.success(), "{line}: {}", stderr(&out));
}

#[test]
fn bind_then_deform_many_poses_equals_deform_in_one_call() {
    let dir = scratch("round-trip");
    let (homer, _) = homer_files(&dir);
    run_ok(&dir, "bind homer.off --cage cage.obj -o homer.weights");
    let line = "deform --weights homer.weights --to posed.obj cage.obj -o out.obj --preview p.png";
    run_ok(&dir, line);
    let read = |file: &str| read_mesh(&dir.join(file)).unwrap();
    assert_close(
        "pose 1",
        &read("out.1.obj"),
        &mapped(&homer, similarity),
        1e-9,
    );
    assert_close("pose 2 (rest)", &read("out.2.obj"), &homer, 1e-9);
    for png in ["p.1.png", "p.2.png"] {
        assert!(dir.join(png).exists(), "{png} missing");
    }
    run_ok(
        &dir,
        "deform homer.off --cage cage.obj --to posed.obj -o one.obj",
    );
    let bytes = |file: &str| fs::read(dir.join(file)).unwrap();
    assert_eq!(bytes("one.obj"), bytes("out.1.obj"));
    run_ok(
        &dir,
        "deform homer.off --cage cage.obj --coords mvc --to posed.obj -o mvc.ply",
    );
    assert_close("mvc", &read("mvc.ply"), &mapped(&homer, similarity), 1e-9);
}

/// Runs `line` (arguments split at spaces) in `dir` and checks the bad-input contract: exit
/// code 2, a message holding each of `phrases`, and no `out*` file written.
fn assert_refused(dir: &Path, line: &str, phrases: &[&str]) {
    let out = run(dir, &line.split(' ').collect::<Vec<_>>());
    let message = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{line}: {message}");
    for phrase in phrases {
        assert!(
            message.contains(phrase),
            "{line}: no \"{phrase}\" in {message}"
        );
    }
    let written: Vec<_> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|name| name.starts_with("out"))
        .collect();
    assert!(written.is_empty(), "{line}: wrote {written:?}");
}

#[test]
fn a_pose_with_its_vertices_renumbered_is_refused_with_exit_2() {
    let dir = scratch("renumbered");
    let (_, cage) = homer_files(&dir);
    // The same shape exported with its vertices in reverse order.
    let n = cage.positions().len() as u32;
    let positions = cage.positions().iter().rev().copied().collect();
    let triangles = cage
        .triangles()
        .iter()
        .map(|t| t.map(|i| n - 1 - i))
        .collect();
    let renumbered = Mesh::new(positions, triangles).unwrap();
    write_mesh(&dir.join("renumbered.obj"), &renumbered).unwrap();
    let phrases = ["renumbered.obj", "triangle 0", "vertex order"];
    let line = "deform homer.off --cage cage.obj --to renumbered.obj -o out.obj";
    assert_refused(&dir, line, &phrases);
    // Among several poses, one bad pose stops the run before any output is written.
    let line = "deform homer.off --cage cage.obj --to posed.obj renumbered.obj -o out.obj";
    assert_refused(&dir, line, &phrases);
}

#[test]
fn green_refuses_a_model_outside_the_cage_with_exit_2() {
    let dir = scratch("outside");
    let homer = model("homer.off");
    write_mesh(&dir.join("homer.off"), &homer).unwrap();
    let c = DVec3::from(homer.positions()[0]);
    write_mesh(&dir.join("small.obj"), &cuboid(c - 0.01, c + 0.01)).unwrap();
    let phrases = [
        "of 5103 model vertices are not strictly inside",
        "the farthest",
    ];
    assert_refused(&dir, "bind homer.off --cage small.obj -o out.w", &phrases);
    // Mean value coordinates only warn.
    let out = run(
        &dir,
        &"bind homer.off --cage small.obj --coords mvc -o w"
            .split(' ')
            .collect::<Vec<_>>(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("warning"), "{}", stderr(&out));
}

#[test]
fn weights_of_another_model_or_cage_are_refused_with_exit_2() {
    let dir = scratch("other-model");
    let (homer, cage) = homer_files(&dir);
    write_mesh(&dir.join("other.off"), &mapped(&homer, |p| p * 0.99)).unwrap();
    write_mesh(&dir.join("other-cage.obj"), &mapped(&cage, |p| p * 1.01)).unwrap();
    let out = run(
        &dir,
        &["bind", "homer.off", "--cage", "cage.obj", "-o", "w.bin"],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let deform = "deform --to posed.obj -o out.obj --weights";
    let cases = [
        (
            "w.bin other.off",
            "other.off: the weights were bound to another model",
        ),
        ("w.bin --cage other-cage.obj", "bound to another rest cage"),
        ("homer.off", "not an obbcage weights file"),
    ];
    for (rest, phrase) in cases {
        assert_refused(&dir, &format!("{deform} {rest}"), &[phrase]);
    }
}

#[test]
fn misplaced_arguments_of_deform_and_bind_are_named() {
    let dir = scratch("misplaced");
    let model = repo_model("tsttorusmodel.off");
    let m = model.to_str().unwrap();
    fs::write(dir.join("rest.obj"), common::box_around(&model)).unwrap();
    // The rest box with its first (lowest) corner pulled out along x: a pose.
    let rest = common::box_around(&model);
    let mut lines: Vec<String> = rest.lines().map(String::from).collect();
    let p: Vec<f64> = lines[0][2..]
        .split_whitespace()
        .map(|w| w.parse().unwrap())
        .collect();
    lines[0] = format!("v {} {} {}", p[0] - 1.0, p[1], p[2]);
    let pose = lines.join("\n") + "\n";
    fs::write(dir.join("pose.obj"), pose).unwrap();
    let error = |args: &[&str]| {
        let out = run(&dir, args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let lines = common::error_lines(&out);
        assert_eq!(lines.len(), 1, "{lines:?}");
        assert!(!dir.join("out.obj").exists() && !dir.join("w.bin").exists());
        lines[0].clone()
    };
    // MODEL after --to: taken as a pose.
    let e = error(&[
        "deform", "--cage", "rest.obj", "--to", "pose.obj", m, "-o", "out.obj",
    ]);
    assert!(
        e.contains("--to takes every file after it as a pose"),
        "{e}"
    );
    // A pose, or the cage, given as MODEL.
    let e = error(&[
        "deform", "pose.obj", "--cage", "rest.obj", "--to", "pose.obj", "-o", "out.obj",
    ]);
    assert!(
        e.contains("it is the cage or a pose of it, not the model"),
        "{e}"
    );
    let e = error(&["bind", "rest.obj", "--cage", "rest.obj", "-o", "w.bin"]);
    assert!(e.contains("it is the cage or a pose of it"), "{e}");
    // The model and the cage swapped.
    let e = error(&["bind", "rest.obj", "--cage", m, "-o", "w.bin"]);
    assert!(e.contains("the two look swapped"), "{e}");
    // In order, it works.
    let out = run(
        &dir,
        &[
            "deform", m, "--cage", "rest.obj", "--to", "pose.obj", "-o", "out.obj",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_damaged_weight_is_bad_input_not_a_failure_of_the_tool() {
    // The fuzz harness's find (issue 36): a weight made huge by a bit flip posed a vertex
    // beyond the coordinates' range, and deform said "please report it" with exit 1.
    let dir = scratch("damaged-weight");
    let model = repo_model("tsttorusmodel.off");
    fs::write(dir.join("rest.obj"), common::box_around(&model)).unwrap();
    let m = model.to_str().unwrap();
    let out = run(
        &dir,
        &["bind", m, "--cage", "rest.obj", "-o", "w.bin", "-q"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut bytes = fs::read(dir.join("w.bin")).unwrap();
    let at = bytes.len() - 8;
    bytes[at..].copy_from_slice(&1e150f64.to_le_bytes());
    fs::write(dir.join("w.bin"), bytes).unwrap();
    let out = run(
        &dir,
        &[
            "deform",
            "--weights",
            "w.bin",
            "--to",
            "rest.obj",
            "-o",
            "out.obj",
        ],
    );
    let lines = common::error_lines(&out);
    assert_eq!(out.status.code(), Some(2), "{lines:?}");
    assert!(
        lines[0].contains("the file may be damaged (bind again)"),
        "{lines:?}"
    );
    assert!(!dir.join("out.obj").exists());
}

#[test]
fn green_coordinates_deform_a_cloth_inside_its_slab() {
    // A cloth thinner than a voxel (`tests/files/flat/cloth.obj`) gets a slab cage; its
    // coordinates keep their promises, and lifting one end of the slab bends the cloth with it.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/files/flat/cloth.obj");
    let cloth = read_mesh(&path).unwrap();
    let made = generate_cage(&cloth, &CageParams::default()).unwrap();
    assert!(made.metrics.slab.is_some(), "{:?}", made.metrics);
    let cage = made.mesh;
    check_exactness("cloth in its slab", &cloth, &cage);
    let green = Weights::green(&cloth, &cage).unwrap();
    // Lift the cage's far end (x at its largest) by a third of the cloth's length.
    let far = cage
        .positions()
        .iter()
        .map(|p| p[0])
        .fold(f64::MIN, f64::max);
    let lift = 1.0 / 3.0;
    let posed = cage
        .map_positions(|p| match p[0] > far - 0.05 {
            true => [p[0], p[1], p[2] + lift],
            false => p,
        })
        .unwrap();
    let bent = green.apply(&posed).unwrap();
    let rise = |x: std::ops::RangeInclusive<f64>| {
        let moved: Vec<f64> = (cloth.positions().iter().zip(bent.positions()))
            .filter(|(p, _)| x.contains(&p[0]))
            .map(|(p, q)| q[2] - p[2])
            .collect();
        assert!(moved.iter().all(|d| d.is_finite()));
        moved.iter().sum::<f64>() / moved.len() as f64
    };
    let (near, middle, end) = (rise(0.0..=0.1), rise(0.45..=0.55), rise(0.9..=1.0));
    assert!(near < 0.25 * lift, "near end rose {near}");
    assert!(end > 0.75 * lift, "far end rose {end}");
    assert!(near < middle && middle < end, "{near} {middle} {end}");
    // The cloth stays a smooth sheet: no vertex leaves the bent slab's span across it.
    for (p, q) in cloth.positions().iter().zip(bent.positions()) {
        assert!(
            (q[1] - p[1]).abs() < 0.05,
            "vertex at {p:?} moved across to {q:?}"
        );
    }
}

/// The box around `mesh` grown by `pad` of its size on each side, each triangle split into
/// four twice (98 vertices, 192 triangles): a cage finer than ours, as an artist's may be.
fn padded_box(mesh: &Mesh, pad: f64) -> Mesh {
    let [lo, hi] = mesh.bounds();
    let (lo, hi) = (DVec3::from(lo), DVec3::from(hi));
    let mut cage = cuboid(lo - pad * (hi - lo), hi + pad * (hi - lo));
    for _ in 0..2 {
        let mut positions = cage.positions().to_vec();
        let mut midpoints = std::collections::HashMap::new();
        let mut triangles = Vec::new();
        for t in cage.triangles() {
            let mut mid = |a: u32, b: u32| {
                *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    let (p, q) = (positions[a as usize], positions[b as usize]);
                    positions.push(std::array::from_fn(|k| (p[k] + q[k]) / 2.0));
                    positions.len() as u32 - 1
                })
            };
            let [a, b, c] = *t;
            let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
            triangles.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        cage = Mesh::new(positions, triangles).unwrap();
    }
    cage
}

#[test]
fn our_cage_posed_by_another_cage_then_poses_the_model() {
    let dir = scratch("cage-by-cage");
    let (homer, cage) = homer_files(&dir);
    // Another cage (an artist's, a rig's): the box of the model, inside ours, so that some
    // of our cage's vertices lie outside it, and with more vertices than ours.
    let other = padded_box(&homer, 0.0);
    assert!(other.positions().len() > cage.positions().len());
    // Within our cage's bounding box too: the two are not taken for a model and cage swapped.
    let ([olo, ohi], [clo, chi]) = (other.bounds(), cage.bounds());
    assert!((0..3).all(|k| clo[k] <= olo[k] && ohi[k] <= chi[k]));
    write_mesh(&dir.join("other.obj"), &other).unwrap();
    write_mesh(&dir.join("other_posed.obj"), &mapped(&other, affine)).unwrap();
    let out = run(
        &dir,
        &"deform cage.obj --cage other.obj --to other_posed.obj -o cage_posed.obj"
            .split(' ')
            .collect::<Vec<_>>(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("so mean value coordinates are used"),
        "{}",
        stderr(&out)
    );
    // Mean value coordinates follow affine maps, outside the cage too.
    let cage_posed = read_mesh(&dir.join("cage_posed.obj")).unwrap();
    assert_close("our cage posed", &cage_posed, &mapped(&cage, affine), 1e-9);
    // The posed cage is our cage's file with only its positions moved.
    let (was, now) = (
        fs::read_to_string(dir.join("cage.obj")).unwrap(),
        fs::read_to_string(dir.join("cage_posed.obj")).unwrap(),
    );
    let faces = |text: &str| -> Vec<String> {
        text.lines()
            .filter(|l| !l.starts_with("v "))
            .map(str::to_string)
            .collect()
    };
    assert_eq!(faces(&was), faces(&now));
    // Then our cage poses the model.
    run_ok(
        &dir,
        "deform homer.off --cage cage.obj --coords mvc --to cage_posed.obj -o homer_posed.obj",
    );
    let posed = read_mesh(&dir.join("homer_posed.obj")).unwrap();
    assert_close("the model posed", &posed, &mapped(&homer, affine), 1e-9);
    // Asked for, Green coordinates refuse a model outside the cage.
    assert_refused(
        &dir,
        "deform cage.obj --cage other.obj --coords green --to other_posed.obj -o out.obj",
        &["not strictly inside"],
    );
}
