//! The fuzz harness (ours): a seeded mutation engine over every input kind the binary reads,
//! and the rule each case must keep. Used by `tests/fuzz.rs` (a few hundred cases per kind)
//! and `examples/fuzz.rs` (as many as asked for).
//!
//! Each case takes a small valid input of one kind ([`Kind`]), mutates it ([`mutate`]: bit flips,
//! truncation, the numbers `nan`, `inf`, `1e308`, `-1`, `4294967296` put in, lines duplicated,
//! deleted and shuffled), and feeds it in one of two ways:
//! - through the binary ([`Runner::run`]), running the command that reads that kind: the
//!   process ends by itself with exit 0, 1 or 2 (no signal, no panic, no hang), writes no
//!   output file when it fails, and leaves its inputs as they were;
//! - in this process ([`in_process`]), about a thousand times faster: the reader the binary
//!   uses, then the library call that takes the input (`check`, the weights' `apply`). No
//!   panic, no signal, and every error one line.

use obbcage::io::{encode_mesh, Format};
use obbcage::{DeformParams, Mesh, Weights};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A small seeded generator (SplitMix64): the same seed gives the same cases on every machine.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// The generator for `seed`.
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A number in `0..n` (`n` > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// The kinds of input: a model in each format (and each PLY and STL encoding), a point cloud,
/// a cage for `check`, a posed cage for `deform`, and a weights file of `bind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A model as OBJ, for `generate`.
    Obj,
    /// A model as OFF, for `generate`.
    Off,
    /// A model as ASCII PLY, for `generate`.
    PlyAscii,
    /// A model as binary PLY, for `generate`.
    PlyBinary,
    /// A model as ASCII STL, for `generate`.
    StlAscii,
    /// A model as binary STL, for `generate`.
    StlBinary,
    /// A model as binary glTF (`.glb`), for `generate`.
    Glb,
    /// A model as glTF JSON with its buffer embedded (`.gltf`), for `generate`.
    Gltf,
    /// A point cloud (`.xyz`), for `generate`.
    Cloud,
    /// A model as an artist's OBJ (split vertices, `vt`, `vn`, groups, a material), written
    /// back by `deform` with only its positions changed.
    DeformObj,
    /// A model as a binary PLY with normals and colours, written back by `deform`.
    DeformPly,
    /// A model as `.glb`, written back by `deform` with the pose as a morph target.
    DeformGlb,
    /// The cage of `check MODEL CAGE`.
    CheckCage,
    /// The posed cage of `deform MODEL --cage REST --to POSE`.
    Pose,
    /// The weights file of `deform --weights W --to POSE`.
    Weights,
    /// A flat model (a square on one plane, OBJ), for `generate`: it gets a slab cage.
    Flat,
}

impl Kind {
    /// Every kind.
    pub const ALL: [Kind; 16] = [
        Kind::Obj,
        Kind::Off,
        Kind::PlyAscii,
        Kind::PlyBinary,
        Kind::StlAscii,
        Kind::StlBinary,
        Kind::Glb,
        Kind::Gltf,
        Kind::Cloud,
        Kind::DeformObj,
        Kind::DeformPly,
        Kind::DeformGlb,
        Kind::CheckCage,
        Kind::Pose,
        Kind::Weights,
        Kind::Flat,
    ];

    /// Its name in the harness's lines.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Obj => "obj",
            Kind::Off => "off",
            Kind::PlyAscii => "ply-ascii",
            Kind::PlyBinary => "ply-binary",
            Kind::StlAscii => "stl-ascii",
            Kind::StlBinary => "stl-binary",
            Kind::Glb => "glb",
            Kind::Gltf => "gltf",
            Kind::Cloud => "cloud",
            Kind::DeformObj => "deform-obj",
            Kind::DeformPly => "deform-ply",
            Kind::DeformGlb => "deform-glb",
            Kind::CheckCage => "check-cage",
            Kind::Pose => "pose",
            Kind::Weights => "weights",
            Kind::Flat => "flat",
        }
    }

    /// The name of the mutated input file.
    pub fn file(self) -> &'static str {
        match self {
            Kind::Obj => "in.obj",
            Kind::Off => "in.off",
            Kind::PlyAscii | Kind::PlyBinary => "in.ply",
            Kind::StlAscii | Kind::StlBinary => "in.stl",
            Kind::Glb => "in.glb",
            Kind::Gltf => "in.gltf",
            Kind::Cloud => "in.xyz",
            Kind::DeformObj => "art.obj",
            Kind::DeformPly => "art.ply",
            Kind::DeformGlb => "art.glb",
            Kind::CheckCage => "cage.obj",
            Kind::Pose => "pose.obj",
            Kind::Weights => "in.weights",
            Kind::Flat => "flat.obj",
        }
    }

    /// Whether the input is binary (mutated by bytes, not by lines and words).
    fn binary(self) -> bool {
        matches!(
            self,
            Kind::PlyBinary
                | Kind::StlBinary
                | Kind::Glb
                | Kind::DeformPly
                | Kind::DeformGlb
                | Kind::Weights
        )
    }
}

/// The unit cube as the model, a cube twice its size around it as the cage.
fn cube(lo: f64, hi: f64) -> Mesh {
    let p = |i: usize| {
        [
            if i & 1 == 0 { lo } else { hi },
            if i & 2 == 0 { lo } else { hi },
            if i & 4 == 0 { lo } else { hi },
        ]
    };
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let triangles = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    Mesh::new((0..8).map(p).collect(), triangles).expect("a cube")
}

/// The model every kind shares: the unit cube.
pub fn model() -> Mesh {
    cube(0.0, 1.0)
}

/// A flat model: the unit square on the plane z = 0.5, as a 3 x 3 grid of vertices.
pub fn flat() -> Mesh {
    let positions = (0..9)
        .map(|i| [(i % 3) as f64 / 2.0, (i / 3) as f64 / 2.0, 0.5])
        .collect();
    let triangles = (0..4)
        .flat_map(|q| {
            let v = (q % 2 + 3 * (q / 2)) as u32;
            [[v, v + 1, v + 4], [v, v + 4, v + 3]]
        })
        .collect();
    Mesh::new(positions, triangles).expect("a square")
}

/// The rest cage: a cube around the model.
pub fn cage() -> Mesh {
    cube(-0.5, 1.5)
}

/// The rest cage with one vertex moved: a pose.
pub fn pose() -> Mesh {
    cage()
        .map_positions(|p| if p == [1.5; 3] { [2.0, 1.5, 1.7] } else { p })
        .expect("finite")
}

fn ascii_ply(mesh: &Mesh) -> Vec<u8> {
    let mut s = format!(
        "ply\nformat ascii 1.0\ncomment written for obbcage's fuzz harness\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\nelement face {}\n\
         property list uchar int vertex_indices\nend_header\n",
        mesh.positions().len(),
        mesh.triangles().len()
    );
    for p in mesh.positions() {
        s += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    for t in mesh.triangles() {
        s += &format!("3 {} {} {}\n", t[0], t[1], t[2]);
    }
    s.into_bytes()
}

fn ascii_stl(mesh: &Mesh) -> Vec<u8> {
    let mut s = String::from("solid written_for_obbcage_fuzz_harness\n");
    for t in mesh.triangles() {
        s += "facet normal 0 0 0\nouter loop\n";
        for &v in t {
            let p = mesh.positions()[v as usize];
            s += &format!("vertex {} {} {}\n", p[0], p[1], p[2]);
        }
        s += "endloop\nendfacet\n";
    }
    s += "endsolid written_for_obbcage_fuzz_harness\n";
    s.into_bytes()
}

/// `model` as an exporter writes it: a vertex per face corner (the positions repeated), a
/// `vt` per corner of a quad, a `vn` per face, an object, groups, a material, smoothing.
fn artists_obj(model: &Mesh) -> Vec<u8> {
    let mut s = String::from("# an artist's cube\nmtllib cube.mtl\no cube\n");
    for t in model.triangles() {
        for &v in t {
            let p = model.positions()[v as usize];
            s += &format!("v {} {} {} 1.0\n", p[0], p[1], p[2]);
        }
    }
    s += "vt 0 0\nvt 1 0\nvt 1 1\n";
    for (f, _) in model.triangles().iter().enumerate() {
        s += &format!("vn 0 0 {}\n", if f % 2 == 0 { 1 } else { -1 });
    }
    s += "g sides\nusemtl skin\ns 1\n";
    for f in 0..model.triangles().len() {
        let c = |k: usize| format!("{}/{}/{}", 3 * f + k + 1, k + 1, f + 1);
        s += &format!("f {} {} {}\n", c(0), c(1), c(2));
        if f == 5 {
            s += "g top\ns off\n";
        }
    }
    s.into_bytes()
}

/// `model` as a binary PLY with normals, colours and a face property.
fn artists_ply(model: &Mesh) -> Vec<u8> {
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\n\
         property float y\nproperty float z\nproperty float nx\nproperty float ny\n\
         property float nz\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n\
         element face {}\nproperty list uchar int vertex_indices\nproperty uchar flags\n\
         end_header\n",
        model.positions().len(),
        model.triangles().len()
    )
    .into_bytes();
    for (i, p) in model.positions().iter().enumerate() {
        let n = p.map(|c| c - 0.5);
        for c in p.iter().chain(&n) {
            out.extend_from_slice(&(*c as f32).to_le_bytes());
        }
        out.extend_from_slice(&[i as u8, 100, 200]);
    }
    for (f, t) in model.triangles().iter().enumerate() {
        out.push(3);
        for &v in t {
            out.extend_from_slice(&(v as i32).to_le_bytes());
        }
        out.push(f as u8);
    }
    out
}

/// The valid input of `kind` the cases mutate.
pub fn seed(kind: Kind) -> Vec<u8> {
    let model = model();
    match kind {
        Kind::Obj => encode_mesh(&model, Format::Obj),
        Kind::Off => encode_mesh(&model, Format::Off),
        Kind::PlyAscii => ascii_ply(&model),
        Kind::PlyBinary => encode_mesh(&model, Format::Ply),
        Kind::StlAscii => ascii_stl(&model),
        Kind::StlBinary => encode_mesh(&model, Format::Stl),
        Kind::Glb => encode_mesh(&model, Format::Glb),
        Kind::Gltf => encode_mesh(&model, Format::Gltf),
        // The cube's corners and its face centres: a cloud with an inside.
        Kind::Cloud => {
            let mut points = model.positions().to_vec();
            points.extend([
                [0.5, 0.5, 0.0],
                [0.5, 0.5, 1.0],
                [0.5, 0.0, 0.5],
                [0.5, 1.0, 0.5],
                [0.0, 0.5, 0.5],
                [1.0, 0.5, 0.5],
            ]);
            let cloud = Mesh::new(points, Vec::new()).expect("a cloud");
            encode_mesh(&cloud, Format::Xyz)
        }
        Kind::DeformObj => artists_obj(&model),
        Kind::DeformPly => artists_ply(&model),
        Kind::DeformGlb => encode_mesh(&model, Format::Glb),
        Kind::CheckCage => encode_mesh(&cage(), Format::Obj),
        Kind::Pose => encode_mesh(&pose(), Format::Obj),
        Kind::Weights => Weights::bind(&model, &cage(), &DeformParams::default())
            .expect("the cube binds to its cage")
            .encode(),
        Kind::Flat => encode_mesh(&flat(), Format::Obj),
    }
}

/// What the text mutations put in: numbers every reader must refuse or take.
const SPECIALS: [&str; 9] = [
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1",
    "4294967296",
    "0.1834111351e308",
    "1e-320",
    "18446744073709551616",
];

/// What the binary mutations write over four or eight bytes.
fn special_bytes(rng: &mut Rng) -> Vec<u8> {
    match rng.below(7) {
        0 => f32::NAN.to_le_bytes().to_vec(),
        1 => f32::INFINITY.to_le_bytes().to_vec(),
        2 => f32::MAX.to_le_bytes().to_vec(),
        3 => u32::MAX.to_le_bytes().to_vec(),
        4 => 0x8000_0000u32.to_le_bytes().to_vec(),
        5 => 1e308f64.to_le_bytes().to_vec(),
        _ => f64::NAN.to_le_bytes().to_vec(),
    }
}

/// One to three mutations of `input`, and their names.
pub fn mutate(input: &[u8], binary: bool, rng: &mut Rng) -> (Vec<u8>, Vec<&'static str>) {
    let mut bytes = input.to_vec();
    let mut done = Vec::new();
    for _ in 0..1 + rng.below(3) {
        let op = rng.below(if binary { 5 } else { 8 });
        let name = match op {
            0 => {
                if !bytes.is_empty() {
                    for _ in 0..1 + rng.below(4) {
                        let at = rng.below(bytes.len());
                        bytes[at] ^= 1 << rng.below(8);
                    }
                }
                "bit flips"
            }
            1 => {
                bytes.truncate(rng.below(bytes.len() + 1));
                "truncation"
            }
            2 | 3 if binary => {
                let value = special_bytes(rng);
                if bytes.len() >= value.len() {
                    let at = rng.below(bytes.len() - value.len() + 1);
                    bytes[at..at + value.len()].copy_from_slice(&value);
                }
                "special bytes"
            }
            4 if binary => {
                // A run of bytes repeated: a record twice.
                if !bytes.is_empty() {
                    let at = rng.below(bytes.len());
                    let len = (1 + rng.below(64)).min(bytes.len() - at);
                    let run = bytes[at..at + len].to_vec();
                    bytes.splice(at..at, run);
                }
                "bytes duplicated"
            }
            2 => {
                replace_word(&mut bytes, rng);
                "number replaced"
            }
            3 => {
                let at = rng.below(bytes.len() + 1);
                let word = format!(" {} ", SPECIALS[rng.below(SPECIALS.len())]);
                bytes.splice(at..at, word.into_bytes());
                "number inserted"
            }
            _ => {
                let mut lines: Vec<Vec<u8>> =
                    bytes.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
                let n = lines.len();
                let (a, b) = (rng.below(n), rng.below(n));
                let name = match op {
                    4 => {
                        let line = lines[a].clone();
                        lines.insert(a, line);
                        "line duplicated"
                    }
                    5 => {
                        lines.remove(a);
                        "line deleted"
                    }
                    6 => {
                        lines.swap(a, b);
                        "lines swapped"
                    }
                    _ => {
                        // A shuffle of a stretch of lines.
                        let (lo, hi) = (a.min(b), a.max(b));
                        for i in (lo + 1..=hi).rev() {
                            let j = lo + rng.below(i - lo + 1);
                            lines.swap(i, j);
                        }
                        "lines shuffled"
                    }
                };
                bytes = lines.join(&b'\n');
                name
            }
        };
        done.push(name);
    }
    (bytes, done)
}

/// Replaces one whitespace-separated word of `bytes` by one of [`SPECIALS`].
fn replace_word(bytes: &mut Vec<u8>, rng: &mut Rng) {
    let words: Vec<(usize, usize)> = {
        let mut out = Vec::new();
        let mut start = None;
        for (i, b) in bytes.iter().enumerate() {
            match (b.is_ascii_whitespace(), start) {
                (false, None) => start = Some(i),
                (true, Some(s)) => {
                    out.push((s, i));
                    start = None;
                }
                _ => {}
            }
        }
        if let Some(s) = start {
            out.push((s, bytes.len()));
        }
        out
    };
    if words.is_empty() {
        return;
    }
    let (s, e) = words[rng.below(words.len())];
    let special = SPECIALS[rng.below(SPECIALS.len())].as_bytes().to_vec();
    bytes.splice(s..e, special);
}

/// The mutated input of case `case` of `kind`, and its mutations: the same for the same seed
/// and case, in both ways of running it.
pub fn case_input(kind: Kind, seed: u64, case: usize) -> (Vec<u8>, Vec<&'static str>) {
    let mut rng = Rng::new(seed ^ (case as u64).wrapping_mul(0x2545_f491_4f6c_dd1d));
    mutate(&self::seed(kind), kind.binary(), &mut rng)
}

/// Runs case `case` of `kind` in this process: the reader of its format, then, for a cage, a
/// pose or weights, the library call the binary makes with it. `Ok(true)` when it was taken
/// (the reader and the call succeeded), `Ok(false)` when refused with a one-line error; `Err`
/// says what broke the rule (a panic, an error of several lines).
pub fn in_process(kind: Kind, seed: u64, case: usize) -> Result<bool, String> {
    use obbcage::io::parse_mesh;
    let (input, _) = case_input(kind, seed, case);
    let run = || -> Result<(), String> {
        let format = match kind {
            Kind::Obj | Kind::CheckCage | Kind::Pose | Kind::Flat => Format::Obj,
            Kind::Off => Format::Off,
            Kind::PlyAscii | Kind::PlyBinary => Format::Ply,
            Kind::StlAscii | Kind::StlBinary => Format::Stl,
            Kind::Glb => Format::Glb,
            Kind::Gltf => Format::Gltf,
            Kind::Cloud => Format::Xyz,
            Kind::DeformObj | Kind::DeformPly | Kind::DeformGlb => {
                return written_back(kind, &input);
            }
            Kind::Weights => {
                let weights = Weights::decode(&input).map_err(|e| e.to_string())?;
                weights.apply(&pose()).map_err(|e| e.to_string())?;
                return Ok(());
            }
        };
        let mesh = parse_mesh(&input, format).map_err(|e| e.to_string())?;
        match kind {
            Kind::CheckCage => {
                obbcage::check::check(&mesh, &model(), &Default::default())
                    .map_err(|e| e.to_string())?;
            }
            Kind::Pose => {
                let weights = Weights::bind(&model(), &cage(), &DeformParams::default())
                    .expect("the cube binds to its cage");
                weights.apply(&mesh).map_err(|e| e.to_string())?;
            }
            _ => {}
        }
        Ok(())
    };
    match std::panic::catch_unwind(run) {
        Ok(Ok(())) => Ok(true),
        Ok(Err(message)) if !message.contains('\n') && !message.is_empty() => Ok(false),
        Ok(Err(message)) => Err(format!("an error that is not one line: {message:?}")),
        Err(_) => Err("a panic".into()),
    }
}

/// A model of a deform kind read, then written back posed (its positions scaled by 1.1) as
/// `deform` writes it, and the bytes written read again.
fn written_back(kind: Kind, input: &[u8]) -> Result<(), String> {
    use obbcage::io::{parse_mesh, ModelFile};
    let format = match kind {
        Kind::DeformObj => Format::Obj,
        Kind::DeformPly => Format::Ply,
        _ => Format::Glb,
    };
    let model = ModelFile::parse(input.to_vec(), format).map_err(|e| e.to_string())?;
    let posed = model
        .mesh()
        .map_positions(|p| p.map(|c| c * 1.1))
        .map_err(|e| e.to_string())?;
    let written = match format {
        Format::Glb => model.encode_poses(&[&posed], Some(2.0), true),
        _ => model.encode_posed(&posed, format),
    };
    match parse_mesh(&written, format) {
        Ok(back) if back.triangles() == model.mesh().triangles() => Ok(()),
        Ok(_) => Err("the file written back has other triangles\n(a finding)".into()),
        Err(e) => Err(format!(
            "the file written back does not read: {e}\n(a finding)"
        )),
    }
}

/// How a case ended, when it broke the rule.
#[derive(Debug, Clone)]
pub struct Finding {
    /// The kind of input.
    pub kind: Kind,
    /// The case number.
    pub case: usize,
    /// The mutations made.
    pub mutations: Vec<&'static str>,
    /// What went wrong: a signal, a panic, an exit code other than 0, 1 or 2, a hang, an output
    /// after a failure, an input changed.
    pub problem: String,
    /// The mutated input, to keep as the regression test's file.
    pub input: Vec<u8>,
    /// The last line of standard error.
    pub stderr: String,
}

/// Exit codes seen, per kind: 0, 1, 2.
#[derive(Debug, Clone, Default)]
pub struct Tally {
    /// Cases that ended with exit 0, 1 and 2.
    pub exits: [usize; 3],
}

/// Runs cases of every kind through the binary, in a folder of its own.
pub struct Runner {
    bin: PathBuf,
    dir: PathBuf,
    timeout: Duration,
    /// The files every case shares, written once: the model, the cage, the pose.
    shared: Vec<(&'static str, Vec<u8>)>,
}

impl Runner {
    /// A runner of `bin` in `dir` (created, and emptied of each case's files after it); a
    /// case running longer than `timeout` is a finding (a hang).
    pub fn new(bin: &Path, dir: &Path, timeout: Duration) -> Runner {
        fs::create_dir_all(dir).expect("the fuzz folder");
        let shared = vec![
            ("model.obj", encode_mesh(&model(), Format::Obj)),
            ("rest.obj", encode_mesh(&cage(), Format::Obj)),
            ("posed.obj", encode_mesh(&pose(), Format::Obj)),
        ];
        for (name, bytes) in &shared {
            fs::write(dir.join(name), bytes).expect("a shared input");
        }
        Runner {
            bin: bin.to_path_buf(),
            dir: dir.to_path_buf(),
            timeout,
            shared,
        }
    }

    /// The command line for `kind` (the mutated input is `kind.file()`); `out` is the output
    /// that must not exist after a failure.
    fn command(kind: Kind) -> (Vec<&'static str>, &'static str) {
        let file = kind.file();
        match kind {
            Kind::CheckCage => (vec!["check", "model.obj", file, "-q"], "none"),
            Kind::DeformObj | Kind::DeformPly | Kind::DeformGlb => (
                vec![
                    "deform",
                    file,
                    "--cage",
                    "rest.obj",
                    "--to",
                    "posed.obj",
                    "-o",
                    match kind {
                        Kind::DeformObj => "out.obj",
                        Kind::DeformPly => "out.ply",
                        _ => "out.glb",
                    },
                    "-q",
                ],
                match kind {
                    Kind::DeformObj => "out.obj",
                    Kind::DeformPly => "out.ply",
                    _ => "out.glb",
                },
            ),
            Kind::Pose => (
                vec![
                    "deform",
                    "model.obj",
                    "--cage",
                    "rest.obj",
                    "--to",
                    file,
                    "-o",
                    "out.obj",
                    "-q",
                ],
                "out.obj",
            ),
            Kind::Weights => (
                vec![
                    "deform",
                    "--weights",
                    file,
                    "--to",
                    "posed.obj",
                    "-o",
                    "out.obj",
                    "-q",
                ],
                "out.obj",
            ),
            _ => (
                vec![
                    "generate",
                    file,
                    "-o",
                    "out.obj",
                    "--resolution",
                    "8",
                    "--report",
                    "report.json",
                    "-q",
                ],
                "out.obj",
            ),
        }
    }

    /// Runs case `case` of `kind` (its input made from `seed` by the case's own generator),
    /// counts its exit in `tally`, and returns what broke the rule, if anything.
    pub fn run(&self, kind: Kind, seed: u64, case: usize, tally: &mut Tally) -> Option<Finding> {
        let (input, mutations) = case_input(kind, seed, case);
        let path = self.dir.join(kind.file());
        fs::write(&path, &input).expect("the case's input");
        let (args, out) = Runner::command(kind);
        let finding = |problem: String, stderr: String| Finding {
            kind,
            case,
            mutations: mutations.clone(),
            problem,
            input: input.clone(),
            stderr,
        };
        let mut child = Command::new(&self.bin)
            .current_dir(&self.dir)
            .args(&args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(fs::File::create(self.dir.join("stderr.txt")).expect("stderr"))
            .spawn()
            .expect("the binary runs");
        let start = Instant::now();
        let status = loop {
            if let Some(status) = child.try_wait().expect("wait") {
                break Some(status);
            }
            if start.elapsed() > self.timeout {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            std::thread::sleep(Duration::from_millis(1));
        };
        let stderr = fs::read_to_string(self.dir.join("stderr.txt")).unwrap_or_default();
        let last = stderr.lines().last().unwrap_or_default().to_string();
        let mut problem = match status {
            None => Some(format!("no end after {:?} (a hang)", self.timeout)),
            Some(s) => match s.code() {
                Some(c @ 0..=2) => {
                    tally.exits[c as usize] += 1;
                    (c != 0 && self.dir.join(out).exists())
                        .then(|| format!("exit {c}, yet {out} was written"))
                }
                Some(101) => Some("a panic (exit 101)".into()),
                Some(c) => Some(format!("exit {c}")),
                None => {
                    use std::os::unix::process::ExitStatusExt;
                    Some(format!("ended by signal {}", s.signal().unwrap_or(0)))
                }
            },
        };
        if problem.is_none() && fs::read(&path).ok().as_deref() != Some(&input[..]) {
            problem = Some(format!("the input {} was changed", kind.file()));
        }
        for (name, bytes) in &self.shared {
            if problem.is_none() && fs::read(self.dir.join(name)).ok().as_deref() != Some(bytes) {
                problem = Some(format!("the input {name} was changed"));
            }
        }
        // Nothing else is left behind (a temporary file of a write that failed).
        if problem.is_none() {
            let mut names: Vec<String> = fs::read_dir(&self.dir)
                .expect("the fuzz folder")
                .map(|e| {
                    e.expect("an entry")
                        .file_name()
                        .to_string_lossy()
                        .into_owned()
                })
                .filter(|n| {
                    !self.shared.iter().any(|(s, _)| s == n)
                        && !["stderr.txt", out, "report.json", kind.file()].contains(&n.as_str())
                })
                .collect();
            names.sort();
            if !names.is_empty() {
                problem = Some(format!("left behind: {}", names.join(", ")));
            }
        }
        for name in [kind.file(), out, "report.json", "stderr.txt"] {
            let _ = fs::remove_file(self.dir.join(name));
        }
        problem.map(|p| finding(p, last))
    }
}
