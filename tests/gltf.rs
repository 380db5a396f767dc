//! glTF 2.0 in and out, and the formats that are refused with what to do instead: a `.glb`
//! made here from a shipped model gives the cage its OBJ gives; a `.gltf` with an external
//! `.bin` and node transforms is read; poses go out as morph targets that the `gltf` crate
//! reads back; compressed files, modellers' formats and a folder of them are refused.
//!
//! Tier: fast (about 10 s in a release build).

use obbcage::io::{encode_mesh, read_mesh, Format};
use obbcage::Mesh;
use std::fs;
use std::path::Path;
use std::process::Output;

mod common;

use common::{box_around, error_lines, files_in, repo_model, run, scratch};

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn run_ok(dir: &Path, args: &[&str]) -> Output {
    let out = run(dir, args);
    assert!(out.status.success(), "{args:?}: {}", stderr(&out));
    out
}

/// `mesh` with its coordinates rounded to `f32`, the precision glTF holds them in.
fn single(mesh: &Mesh) -> Mesh {
    mesh.map_positions(|p| p.map(|c| f64::from(c as f32)))
        .unwrap()
}

#[test]
fn a_glb_gives_the_cage_of_its_obj() {
    let dir = scratch("same-cage");
    let model = single(&read_mesh(&repo_model("dino_decimated.off")).unwrap());
    fs::write(dir.join("dino.obj"), encode_mesh(&model, Format::Obj)).unwrap();
    fs::write(dir.join("dino.glb"), encode_mesh(&model, Format::Glb)).unwrap();
    let back = read_mesh(&dir.join("dino.glb")).unwrap();
    assert_eq!(back.positions(), model.positions());
    assert_eq!(back.triangles(), model.triangles());
    run_ok(&dir, &["generate", "dino.obj", "-o", "from_obj.obj", "-q"]);
    run_ok(&dir, &["generate", "dino.glb", "-o", "from_glb.obj", "-q"]);
    let bytes = |name: &str| fs::read(dir.join(name)).unwrap();
    assert_eq!(
        bytes("from_obj.obj"),
        bytes("from_glb.obj"),
        "the two cages"
    );
    // A cage written as .glb reads back as the cage, in single precision; and again the same bytes.
    run_ok(&dir, &["generate", "dino.glb", "-o", "cage.glb", "-q"]);
    let cage = read_mesh(&dir.join("from_obj.obj")).unwrap();
    let glb = read_mesh(&dir.join("cage.glb")).unwrap();
    assert_eq!(glb.positions(), single(&cage).positions());
    assert_eq!(glb.triangles(), cage.triangles());
    run_ok(&dir, &["generate", "dino.glb", "-o", "again.glb", "-q"]);
    assert_eq!(bytes("cage.glb"), bytes("again.glb"));
    // check and bind take it too.
    run_ok(&dir, &["check", "dino.glb", "cage.glb", "-q"]);
    run_ok(
        &dir,
        &[
            "bind",
            "dino.glb",
            "--cage",
            "cage.glb",
            "-o",
            "w.weights",
            "-q",
        ],
    );
}

/// A quad (two triangles) in a buffer, and the JSON of a file whose scene has it twice: under
/// a node moved by (10, 0, 0) and, under that, a child scaled by 2.
fn quad_gltf(uri: &str) -> (Vec<u8>, String) {
    let mut bin = Vec::new();
    for p in [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ] {
        for c in p {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    for c in [0.0f32, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0] {
        bin.extend_from_slice(&c.to_le_bytes());
    }
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],
"nodes":[{{"mesh":0,"translation":[10,0,0],"children":[1],"name":"parent"}},{{"mesh":0,"scale":[2,2,2],"name":"child"}}],
"materials":[{{"name":"red","pbrMetallicRoughness":{{"baseColorFactor":[1,0,0,1]}}}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_0":2}},"indices":1,"material":0}}]}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
{{"bufferView":1,"componentType":5123,"count":6,"type":"SCALAR"}},
{{"bufferView":2,"componentType":5126,"count":4,"type":"VEC2"}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":48}},{{"buffer":0,"byteOffset":48,"byteLength":12}},{{"buffer":0,"byteOffset":60,"byteLength":32}}],
"buffers":[{{"byteLength":92,"uri":"{uri}"}}]}}"#
    );
    (bin, json)
}

#[test]
fn a_gltf_with_an_external_bin_and_node_transforms_is_read() {
    let dir = scratch("external");
    let (bin, json) = quad_gltf("quad%20data.bin");
    fs::write(dir.join("quad data.bin"), &bin).unwrap();
    fs::write(dir.join("quad.gltf"), json).unwrap();
    let mesh = read_mesh(&dir.join("quad.gltf")).unwrap();
    // The parent at x + 10, the child at 2x + 10 (its parent's translation, then its scale).
    let want: Vec<[f64; 3]> = [
        [10.0, 0.0, 0.0],
        [11.0, 0.0, 0.0],
        [11.0, 1.0, 0.0],
        [10.0, 1.0, 0.0],
        [12.0, 0.0, 0.0],
        [12.0, 2.0, 0.0],
        [10.0, 2.0, 0.0],
    ]
    .to_vec();
    // The child's first corner (10, 0, 0) welds with the parent's.
    assert_eq!(mesh.positions(), want);
    assert_eq!(mesh.triangles().len(), 4);
    assert_eq!(mesh.triangles()[2], [0, 4, 5]);
    // The same file with its buffer embedded reads the same.
    let data = format!("data:application/octet-stream;base64,{}", base64(&bin));
    let (_, embedded) = quad_gltf(&data);
    fs::write(dir.join("embedded.gltf"), embedded).unwrap();
    assert_eq!(read_mesh(&dir.join("embedded.gltf")).unwrap(), mesh);
    // A missing .bin: exit 2, one line naming it.
    fs::remove_file(dir.join("quad data.bin")).unwrap();
    let out = run(&dir, &["generate", "quad.gltf", "-o", "out.obj"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert_eq!(error_lines(&out).len(), 1, "{}", stderr(&out));
    assert!(stderr(&out).contains("quad data.bin"), "{}", stderr(&out));
}

fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            out.push(if k <= chunk.len() {
                ALPHABET[(n >> (18 - 6 * k) & 63) as usize] as char
            } else {
                '='
            });
        }
    }
    out
}

#[test]
fn a_gltf_model_keeps_its_nodes_materials_and_attributes_with_the_poses_as_targets() {
    let dir = scratch("gltf-model");
    let (bin, json) = quad_gltf("quad.bin");
    fs::write(dir.join("quad.bin"), &bin).unwrap();
    fs::write(dir.join("quad.gltf"), json).unwrap();
    // A box around both instances (x 10 to 12, y 0 to 2, z 0), moved by 1 along x, and
    // scaled by 2 about the origin.
    let cage = |f: &dyn Fn([f64; 3]) -> [f64; 3]| {
        let mut text = String::new();
        for i in 0..8 {
            let p = [
                if i & 1 == 0 { 9.0 } else { 13.0 },
                if i & 2 == 0 { -1.0 } else { 3.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            ];
            let q = f(p);
            text += &format!("v {} {} {}\n", q[0], q[1], q[2]);
        }
        text + "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n"
    };
    fs::write(dir.join("cage.obj"), cage(&|p| p)).unwrap();
    fs::write(dir.join("moved.obj"), cage(&|p| [p[0] + 1.0, p[1], p[2]])).unwrap();
    fs::write(dir.join("scaled.obj"), cage(&|p| p.map(|c| 2.0 * c))).unwrap();
    let line = [
        "deform",
        "quad.gltf",
        "--cage",
        "cage.obj",
        "--to",
        "moved.obj",
        "scaled.obj",
    ];
    for out in ["out.glb", "again.glb", "out.gltf"] {
        let mut args = line.to_vec();
        args.extend(["-o", out, "--animate", "4"]);
        run_ok(&dir, &args);
    }
    let bytes = |name: &str| fs::read(dir.join(name)).unwrap();
    assert_eq!(bytes("out.glb"), bytes("again.glb"), "rerun");
    // The .gltf has its buffer embedded: it reads alone.
    fs::remove_file(dir.join("quad.bin")).unwrap();
    assert_eq!(
        read_mesh(&dir.join("out.gltf")).unwrap(),
        read_mesh(&dir.join("out.glb")).unwrap()
    );

    let file = gltf::Gltf::from_slice(&bytes("out.glb")).unwrap();
    let document = &file.document;
    let names: Vec<_> = document
        .nodes()
        .map(|n| n.name().unwrap().to_string())
        .collect();
    assert_eq!(names, ["parent", "child"]);
    assert_eq!(
        document.nodes().next().unwrap().transform().decomposed().0,
        [10.0, 0.0, 0.0]
    );
    assert_eq!(document.materials().next().unwrap().name(), Some("red"));
    let blob = file.blob.clone().unwrap();
    let primitive = document
        .meshes()
        .next()
        .unwrap()
        .primitives()
        .next()
        .unwrap();
    assert_eq!(primitive.material().name(), Some("red"));
    let reader = primitive.reader(|_| Some(&blob));
    let uv: Vec<[f32; 2]> = reader.read_tex_coords(0).unwrap().into_f32().collect();
    assert_eq!(uv, [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
    let base: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
    assert_eq!(
        base,
        [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0]
        ]
    );
    let targets: Vec<Vec<[f32; 3]>> = reader
        .read_morph_targets()
        .map(|(p, _, _)| p.unwrap().collect())
        .collect();
    assert_eq!(targets.len(), 2);
    // In the parent node's frame (x + 10): moved by (1, 0, 0); scaled, each corner moved by
    // itself in the world, its local position plus (10, 0, 0).
    for (v, (moved, scaled)) in targets[0].iter().zip(&targets[1]).enumerate() {
        for k in 0..3 {
            let want = [1.0, 0.0, 0.0][k];
            assert!(
                (moved[k] - want).abs() < 1e-5,
                "vertex {v} moved: {moved:?}"
            );
            let want = base[v][k] + [10.0, 0.0, 0.0][k];
            assert!(
                (scaled[k] - want).abs() < 1e-5,
                "vertex {v} scaled: {scaled:?}"
            );
        }
    }
    let animation = document.animations().next().expect("an animation");
    assert_eq!(animation.channels().count(), 2, "both nodes");
}

#[test]
fn poses_go_out_as_morph_targets_and_an_animation() {
    let dir = scratch("morph");
    fs::copy(repo_model("spot.obj"), dir.join("spot.obj")).unwrap();
    let cage = box_around(&dir.join("spot.obj"));
    fs::write(dir.join("cage.obj"), &cage).unwrap();
    for (k, (dx, s)) in [(0.5, 1.0), (-0.2, 1.4)].iter().enumerate() {
        let posed: String = cage
            .lines()
            .map(|line| match line.strip_prefix("v ") {
                Some(rest) => {
                    let p: Vec<f64> = rest.split(' ').map(|w| w.parse().unwrap()).collect();
                    format!("v {} {} {}\n", p[0] * s + dx, p[1], p[2] * s)
                }
                None => format!("{line}\n"),
            })
            .collect();
        fs::write(dir.join(format!("pose{}.obj", k + 1)), posed).unwrap();
    }
    let deform = |extra: &[&str]| {
        let mut args = vec![
            "deform",
            "spot.obj",
            "--cage",
            "cage.obj",
            "--to",
            "pose1.obj",
            "pose2.obj",
        ];
        args.extend(extra);
        stderr(&run_ok(&dir, &args))
    };
    let said = deform(&["-o", "out.glb", "--animate", "2"]);
    // The targets hold positions only, and the run says so.
    assert!(
        said.contains("the morph targets move positions only"),
        "{said}"
    );
    deform(&["-o", "again.glb", "--animate", "2"]);
    let said = deform(&["-o", "out.obj"]);
    assert!(!said.contains("morph targets"), "{said}");
    let bytes = |name: &str| fs::read(dir.join(name)).unwrap();
    assert_eq!(bytes("out.glb"), bytes("again.glb"), "rerun");
    assert!(!dir.join("out.1.glb").exists());

    let file = gltf::Gltf::from_slice(&bytes("out.glb")).unwrap();
    let blob = file.blob.clone().unwrap();
    let mesh = file.document.meshes().next().unwrap();
    let primitive = mesh.primitives().next().unwrap();
    let reader = primitive.reader(|_| Some(&blob));
    let base: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
    let targets: Vec<Vec<[f32; 3]>> = reader
        .read_morph_targets()
        .map(|(positions, _, _)| positions.unwrap().collect())
        .collect();
    assert_eq!(targets.len(), 2, "two morph targets");
    let rest = read_mesh(&dir.join("spot.obj")).unwrap();
    assert_eq!(base.len(), rest.positions().len());
    for (k, target) in targets.iter().enumerate() {
        let want = read_mesh(&dir.join(format!("out.{}.obj", k + 1))).unwrap();
        for (v, ((b, d), w)) in base.iter().zip(target).zip(want.positions()).enumerate() {
            for a in 0..3 {
                let got = f64::from(b[a] + d[a]);
                assert!(
                    (got - w[a]).abs() < 1e-5,
                    "pose {} vertex {v}: {got} against {}",
                    k + 1,
                    w[a]
                );
            }
        }
    }
    let animation = file.document.animations().next().expect("an animation");
    let sampler = animation.samplers().next().unwrap();
    assert_eq!(
        sampler.interpolation(),
        gltf::animation::Interpolation::Step
    );
    assert_eq!(sampler.input().count(), 3, "rest, pose 1, pose 2");
    assert_eq!(sampler.input().max(), Some(serde_json::json!([1.0])));
}

/// The refusals' contract: exit 2, one error line naming the file, nothing written.
fn assert_refused(dir: &Path, args: &[&str], phrase: &str) {
    let before = files_in(dir);
    let out = run(dir, args);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
    let lines = error_lines(&out);
    assert_eq!(lines.len(), 1, "{args:?}: {}", stderr(&out));
    assert!(lines[0].contains(phrase), "{args:?}: {}", lines[0]);
    assert_eq!(files_in(dir), before, "{args:?} wrote a file");
}

#[test]
fn modellers_formats_and_compressed_gltf_are_refused_with_what_to_do() {
    let dir = scratch("refused");
    fs::write(dir.join("box.obj"), box_around(&repo_model("spot.obj"))).unwrap();
    for extension in [
        "fbx", "blend", "usd", "usda", "usdc", "usdz", "3ds", "dae", "FBX",
    ] {
        let name = format!("model.{extension}");
        fs::write(dir.join(&name), b"not read").unwrap();
        let phrase = "export glTF or OBJ";
        assert_refused(&dir, &["generate", &name, "-o", "out.obj"], phrase);
        assert_refused(&dir, &["check", &name, "box.obj"], phrase);
        assert_refused(
            &dir,
            &["bind", &name, "--cage", "box.obj", "-o", "out.w"],
            phrase,
        );
        assert_refused(
            &dir,
            &[
                "deform", &name, "--cage", "box.obj", "--to", "box.obj", "-o", "out.obj",
            ],
            phrase,
        );
        fs::remove_file(dir.join(&name)).unwrap();
    }
    for (extension, name) in [
        ("KHR_draco_mesh_compression", "Draco"),
        ("EXT_meshopt_compression", "meshopt"),
    ] {
        let json = format!(
            r#"{{"asset":{{"version":"2.0"}},"extensionsUsed":["{extension}"],"extensionsRequired":["{extension}"]}}"#
        );
        fs::write(dir.join("packed.gltf"), json).unwrap();
        assert_refused(
            &dir,
            &["generate", "packed.gltf", "-o", "out.obj"],
            &format!("compressed with {name}"),
        );
    }
    fs::remove_file(dir.join("packed.gltf")).unwrap();
}

#[test]
fn a_batch_over_a_folder_without_a_readable_model_is_refused() {
    let dir = scratch("batch");
    let models = dir.join("models");
    fs::create_dir(&models).unwrap();
    for name in ["a.fbx", "b.fbx", "c.blend", "notes.txt"] {
        fs::write(models.join(name), b"x").unwrap();
    }
    let out = run(&dir, &["batch", "models", "--out-dir", "out"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let lines = error_lines(&out);
    assert_eq!(lines.len(), 1, "{}", stderr(&out));
    assert!(
        lines[0].contains(".blend (1), .fbx (2), .txt (1)"),
        "{}",
        lines[0]
    );
    assert!(!dir.join("out").exists(), "the out dir was made");
}
