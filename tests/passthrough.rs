//! `obbcage deform` writes the model as it came in, with only its positions changed: a
//! textured OBJ with seams (split vertices, `vt`, `vn`, groups, a material, smoothing) and
//! PLY files with colours, uv and normals, made here from it.
//!
//! Tier: fast (a few seconds).

use glam::{DQuat, DVec3};
use obbcage::io::read_mesh;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Output;

mod common;

use common::{box_around, run, scratch};

/// Spot with a vertex for each (position, uv) pair: see the file's first lines.
fn seams() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/files/passthrough/spot_seams.obj")
}

fn run_ok(dir: &Path, args: &[&str]) -> Output {
    let out = run(dir, args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The box cage around the model in `dir/model` as `cage.obj`, and the same box moved by
/// `pose` as `posed.obj`.
fn cages(dir: &Path, model: &str, pose: impl Fn(DVec3) -> DVec3) {
    let text = box_around(&dir.join(model));
    fs::write(dir.join("cage.obj"), &text).unwrap();
    let posed: String = text
        .lines()
        .map(|line| match line.strip_prefix("v ") {
            Some(rest) => {
                let p: Vec<f64> = rest.split(' ').map(|w| w.parse().unwrap()).collect();
                let q = pose(DVec3::new(p[0], p[1], p[2]));
                format!("v {} {} {}\n", q.x, q.y, q.z)
            }
            None => format!("{line}\n"),
        })
        .collect();
    fs::write(dir.join("posed.obj"), posed).unwrap();
}

fn rotation() -> DQuat {
    DQuat::from_axis_angle(DVec3::new(1.0, 2.0, -0.5).normalize(), 0.7)
}

/// Splits an OBJ line into its keyword and the numbers after it (`None` for a line whose
/// words are not all numbers).
fn numbers(line: &str) -> (&str, Option<Vec<f64>>) {
    let mut words = line.split_whitespace();
    let keyword = words.next().unwrap_or("");
    (keyword, words.map(|w| w.parse().ok()).collect())
}

/// Asserts that `got` has `want`'s lines, each `v` and `vn` line with the same keyword and
/// numbers within `tolerance` (after `map`, which gives the expected numbers of a line), and
/// every other line byte for byte.
fn assert_lines(got: &str, want: &str, tolerance: f64, map: impl Fn(&str, &[f64]) -> Vec<f64>) {
    let (got, want): (Vec<&str>, Vec<&str>) = (got.lines().collect(), want.lines().collect());
    assert_eq!(got.len(), want.len(), "line count");
    for (n, (g, w)) in got.iter().zip(&want).enumerate() {
        let (keyword, expected) = numbers(w);
        if keyword == "v" || keyword == "vn" {
            let expected = map(keyword, &expected.unwrap());
            let (k, found) = numbers(g);
            let found = found.unwrap_or_else(|| panic!("line {}: {g}", n + 1));
            assert_eq!(k, keyword, "line {}", n + 1);
            assert_eq!(found.len(), expected.len(), "line {}: {g}", n + 1);
            for (a, b) in found.iter().zip(&expected) {
                assert!(
                    (a - b).abs() <= tolerance,
                    "line {}: {g} against {expected:?}",
                    n + 1
                );
            }
        } else {
            assert_eq!(g, w, "line {}", n + 1);
        }
    }
}

fn count(text: &str, keyword: &str) -> usize {
    text.lines()
        .filter(|l| l.split_whitespace().next() == Some(keyword))
        .count()
}

#[test]
fn an_obj_with_seams_comes_back_with_only_its_positions_and_normals_moved() {
    let dir = scratch("obj");
    fs::copy(seams(), dir.join("spot.obj")).unwrap();
    let input = fs::read_to_string(dir.join("spot.obj")).unwrap();
    cages(&dir, "spot.obj", |p| rotation() * p * 1.5);

    // The rest pose: the input back, but for the last digits of its numbers.
    let out = run_ok(
        &dir,
        &[
            "deform", "spot.obj", "--cage", "cage.obj", "--to", "cage.obj", "-o", "rest.obj",
        ],
    );
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("2930 vertices (3225 in the file)"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rest = fs::read_to_string(dir.join("rest.obj")).unwrap();
    assert_lines(&rest, &input, 1e-9, |_, p| p.to_vec());
    assert_eq!(count(&rest, "v"), 3225, "the split vertices kept");

    // A rotation and scale of the cage (Green coordinates follow similarities): every `v`
    // and `vn` line moved with it, every other line as it was.
    run_ok(
        &dir,
        &[
            "deform",
            "spot.obj",
            "--cage",
            "cage.obj",
            "--to",
            "posed.obj",
            "-o",
            "posed.obj.obj",
        ],
    );
    let posed = fs::read_to_string(dir.join("posed.obj.obj")).unwrap();
    for keyword in ["v", "vt", "vn", "f"] {
        assert_eq!(
            count(&posed, keyword),
            count(&input, keyword),
            "{keyword} lines"
        );
    }
    assert_lines(&posed, &input, 1e-6, |keyword, p| {
        let q = DVec3::new(p[0], p[1], p[2]);
        let moved = if keyword == "v" {
            rotation() * q * 1.5
        } else {
            rotation() * q
        };
        moved.to_array().to_vec()
    });
    // The welded mesh is the same as the one written from the mesh alone.
    let from_file = read_mesh(&dir.join("posed.obj.obj")).unwrap();
    run_ok(
        &dir,
        &[
            "deform",
            "spot.obj",
            "--cage",
            "cage.obj",
            "--to",
            "posed.obj",
            "-o",
            "posed.off",
        ],
    );
    let welded = read_mesh(&dir.join("posed.off")).unwrap();
    assert_eq!(from_file.triangles(), welded.triangles());
    for (a, b) in from_file.positions().iter().zip(welded.positions()) {
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-5, "{a:?} against {b:?}");
        }
    }
    // Byte-identical reruns.
    run_ok(
        &dir,
        &[
            "deform",
            "spot.obj",
            "--cage",
            "cage.obj",
            "--to",
            "posed.obj",
            "-o",
            "again.obj",
        ],
    );
    assert_eq!(
        fs::read(dir.join("again.obj")).unwrap(),
        fs::read(dir.join("posed.obj.obj")).unwrap()
    );
}

#[test]
fn under_a_stretch_only_the_v_lines_of_a_textured_obj_change() {
    let dir = scratch("stretch");
    fs::copy(common::repo_model("spot.obj"), dir.join("spot.obj")).unwrap();
    let input = fs::read_to_string(dir.join("spot.obj")).unwrap();
    cages(&dir, "spot.obj", |p| {
        DVec3::new(p.x * 1.7, p.y + 0.3 * p.x, p.z)
    });
    run_ok(
        &dir,
        &[
            "deform",
            "spot.obj",
            "--cage",
            "cage.obj",
            "--to",
            "posed.obj",
            "-o",
            "out.obj",
        ],
    );
    let output = fs::read_to_string(dir.join("out.obj")).unwrap();
    let (lines, want): (Vec<&str>, Vec<&str>) = (output.lines().collect(), input.lines().collect());
    assert_eq!(lines.len(), want.len());
    let mut moved = 0;
    for (n, (got, was)) in lines.iter().zip(&want).enumerate() {
        if was.starts_with("v ") {
            assert!(got.starts_with("v "), "line {}: {got}", n + 1);
            moved += usize::from(got != was);
        } else {
            assert_eq!(got, was, "line {}", n + 1);
        }
    }
    assert_eq!(count(&output, "vt"), 3225);
    assert!(moved > 2900, "{moved} of 2930 v lines moved");
}

/// The OBJ's vertices, uv and normals as a PLY with colours too (`binary` little endian
/// floats, or ASCII), and a face property.
fn ply_from_obj(obj: &str, binary: bool) -> Vec<u8> {
    let mut positions = Vec::new();
    let mut uvs = Vec::new();
    let mut normals = Vec::new();
    let mut faces = Vec::new();
    for line in obj.lines() {
        let (keyword, values) = numbers(line);
        match keyword {
            "v" => positions.push(values.unwrap()),
            "vt" => uvs.push(values.unwrap()),
            "vn" => normals.push(values.unwrap()),
            "f" => faces.push(
                line.split_whitespace()
                    .skip(1)
                    .map(|c| {
                        let ids: Vec<usize> = c.split('/').map(|i| i.parse().unwrap()).collect();
                        (ids[0] - 1, ids[1] - 1, ids[2] - 1)
                    })
                    .collect::<Vec<_>>(),
            ),
            _ => {}
        }
    }
    // Each vertex's uv and normal, from the first corner that names it.
    let mut uv = vec![[0.0; 2]; positions.len()];
    let mut normal = vec![[0.0; 3]; positions.len()];
    for face in &faces {
        for &(v, t, n) in face {
            uv[v] = [uvs[t][0], uvs[t][1]];
            normal[v] = [normals[n][0], normals[n][1], normals[n][2]];
        }
    }
    let header = format!(
        "ply\nformat {} 1.0\ncomment made by tests/passthrough.rs\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\nproperty float nx\n\
         property float ny\nproperty float nz\nproperty uchar red\nproperty uchar green\n\
         property uchar blue\nproperty float s\nproperty float t\nelement face {}\n\
         property list uchar int vertex_indices\nproperty uchar flags\nend_header\n",
        if binary {
            "binary_little_endian"
        } else {
            "ascii"
        },
        positions.len(),
        faces.len()
    );
    let mut out = header.into_bytes();
    for (i, p) in positions.iter().enumerate() {
        let colour = [(i % 256) as u8, (i * 7 % 256) as u8, 200];
        if binary {
            for c in p.iter().chain(&normal[i]) {
                out.extend_from_slice(&(*c as f32).to_le_bytes());
            }
            out.extend_from_slice(&colour);
            for c in uv[i] {
                out.extend_from_slice(&(c as f32).to_le_bytes());
            }
        } else {
            let n = normal[i];
            out.extend_from_slice(
                format!(
                    "{} {} {} {} {} {} {} {} {} {} {}\n",
                    p[0],
                    p[1],
                    p[2],
                    n[0],
                    n[1],
                    n[2],
                    colour[0],
                    colour[1],
                    colour[2],
                    uv[i][0],
                    uv[i][1]
                )
                .as_bytes(),
            );
        }
    }
    for (f, face) in faces.iter().enumerate() {
        if binary {
            out.push(face.len() as u8);
            for c in face {
                out.extend_from_slice(&(c.0 as i32).to_le_bytes());
            }
            out.push((f % 3) as u8);
        } else {
            let ids: Vec<String> = face.iter().map(|c| c.0.to_string()).collect();
            out.extend_from_slice(
                format!("{} {} {}\n", face.len(), ids.join(" "), f % 3).as_bytes(),
            );
        }
    }
    out
}

#[test]
fn a_ply_with_colours_uv_and_normals_keeps_them() {
    let dir = scratch("ply");
    let obj = fs::read_to_string(seams()).unwrap();
    for binary in [false, true] {
        let input = ply_from_obj(&obj, binary);
        fs::write(dir.join("spot.ply"), &input).unwrap();
        cages(&dir, "spot.ply", |p| rotation() * p * 1.5);
        let deform = |to: &str, out: &str| {
            run_ok(
                &dir,
                &[
                    "deform", "spot.ply", "--cage", "cage.obj", "--to", to, "-o", out,
                ],
            );
            fs::read(dir.join(out)).unwrap()
        };
        let rest = deform("cage.obj", "rest.ply");
        let posed = deform("posed.obj", "posed.ply");
        assert_eq!(posed, deform("posed.obj", "again.ply"), "rerun");
        let body = input
            .windows(11)
            .position(|w| w == b"end_header\n")
            .unwrap()
            + 11;
        assert_eq!(rest[..body], input[..body], "the header");
        assert_eq!(posed[..body], input[..body], "the header");
        if binary {
            assert_eq!(rest.len(), input.len());
            assert_eq!(posed.len(), input.len());
            let vertices = count(&obj, "v");
            let record = 4 * 8 + 3;
            // Colours and uv, then the faces, byte for byte.
            for v in 0..vertices {
                let at = body + v * record;
                for file in [&rest, &posed] {
                    assert_eq!(
                        file[at + 24..at + record],
                        input[at + 24..at + record],
                        "vertex {v}"
                    );
                }
                let read = |file: &[u8], k: usize| {
                    f32::from_le_bytes(file[at + 4 * k..at + 4 * k + 4].try_into().unwrap()) as f64
                };
                let p = DVec3::new(read(&input, 0), read(&input, 1), read(&input, 2));
                let n = DVec3::new(read(&input, 3), read(&input, 4), read(&input, 5));
                let want = (rotation() * p * 1.5).to_array();
                let want_n = (rotation() * n).to_array();
                for k in 0..3 {
                    assert!((read(&rest, k) - p[k]).abs() < 1e-6, "vertex {v} at rest");
                    assert!((read(&posed, k) - want[k]).abs() < 1e-5, "vertex {v} posed");
                    assert!(
                        (read(&posed, 3 + k) - want_n[k]).abs() < 1e-5,
                        "normal {v} posed"
                    );
                }
            }
            let faces = body + vertices * record;
            assert_eq!(posed[faces..], input[faces..], "the faces");
        } else {
            let text = |bytes: &[u8]| String::from_utf8(bytes[body..].to_vec()).unwrap();
            let (input, rest, posed) = (text(&input), text(&rest), text(&posed));
            let vertices = count(&obj, "v");
            for (k, ((i, r), p)) in input
                .lines()
                .zip(rest.lines())
                .zip(posed.lines())
                .enumerate()
            {
                if k >= vertices {
                    assert_eq!(r, i, "face line {k}");
                    assert_eq!(p, i, "face line {k}");
                    continue;
                }
                let words = |l: &str| l.split(' ').map(str::to_string).collect::<Vec<_>>();
                let (wi, wr, wp) = (words(i), words(r), words(p));
                assert_eq!(wr[6..], wi[6..], "line {k}: colours and uv");
                assert_eq!(wp[6..], wi[6..], "line {k}: colours and uv");
                let value = |w: &[String], k: usize| w[k].parse::<f64>().unwrap();
                let q = DVec3::new(value(&wi, 0), value(&wi, 1), value(&wi, 2));
                let want = (rotation() * q * 1.5).to_array();
                for a in 0..3 {
                    assert!((value(&wr, a) - q[a]).abs() < 1e-9, "line {k} at rest");
                    assert!((value(&wp, a) - want[a]).abs() < 1e-6, "line {k} posed");
                }
            }
            assert_eq!(input.lines().count(), posed.lines().count());
        }
    }
}
