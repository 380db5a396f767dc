//! Tests of the readers and writers: round trips, every kind of bad input, atomic writes.

use super::*;

/// A scratch directory removed when the test ends.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let dir =
            std::env::temp_dir().join(format!("obbcage-io-test-{tag}-{}-{n}", std::process::id()));
        fs::create_dir_all(&dir).expect("create test directory");
        TempDir(dir)
    }

    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    fn names(&self) -> Vec<String> {
        let mut names: Vec<String> = fs::read_dir(&self.0)
            .expect("list test directory")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

const ALL: [Format; 4] = [Format::Obj, Format::Off, Format::Ply, Format::Stl];

fn mesh(positions: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Mesh {
    Mesh::new(positions, triangles).expect("valid test mesh")
}

fn parse(text: &str, format: Format) -> Result<Mesh, ParseError> {
    parse_mesh(text.as_bytes(), format)
}

fn message(result: Result<Mesh, ParseError>, name: &str) -> String {
    result
        .expect_err("should fail")
        .at(Path::new(name))
        .to_string()
}

/// Values whose decimal form is tricky: shortest round-trip digits, signed zero, extremes,
/// subnormals.
fn awkward_mesh() -> Mesh {
    mesh(
        vec![
            [0.1, 1.0 / 3.0, -0.0],
            [std::f64::consts::PI, -2.5e-7, 1e50],
            [1e-100, -1e50, -2.5e-99],
            [123456789.12345679, -1e16, 1e-5],
            [7.0, 8.0, 9.0],
        ],
        vec![[0, 1, 2], [0, 2, 3], [3, 2, 1]],
    )
}

fn bits(mesh: &Mesh) -> Vec<[u64; 3]> {
    mesh.positions()
        .iter()
        .map(|p| p.map(f64::to_bits))
        .collect()
}

/// A tetrahedron whose vertices first appear in index order, with f32-exact coordinates,
/// so that even STL (which drops unreferenced vertices and stores f32) reproduces it.
fn tetrahedron() -> Mesh {
    mesh(
        vec![
            [0.0, 0.0, 0.0],
            [1.5, 0.0, 0.0],
            [0.0, 2.25, 0.0],
            [0.0, 0.0, -3.125],
        ],
        vec![[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]],
    )
}

/// A unit cube as six separate quads, four fresh vertices each.
fn cube_corners() -> Vec<[f64; 3]> {
    let faces: [[[f64; 3]; 4]; 6] = [
        [[0., 0., 0.], [0., 1., 0.], [1., 1., 0.], [1., 0., 0.]],
        [[0., 0., 1.], [1., 0., 1.], [1., 1., 1.], [0., 1., 1.]],
        [[0., 0., 0.], [1., 0., 0.], [1., 0., 1.], [0., 0., 1.]],
        [[0., 1., 0.], [0., 1., 1.], [1., 1., 1.], [1., 1., 0.]],
        [[0., 0., 0.], [0., 0., 1.], [0., 1., 1.], [0., 1., 0.]],
        [[1., 0., 0.], [1., 1., 0.], [1., 1., 1.], [1., 0., 1.]],
    ];
    faces.iter().flatten().copied().collect()
}

fn cube_obj() -> String {
    let mut s = String::from("# cube as 6 quads\n");
    for p in cube_corners() {
        s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for f in 0..6 {
        s += &format!(
            "f {} {} {} {}\n",
            4 * f + 1,
            4 * f + 2,
            4 * f + 3,
            4 * f + 4
        );
    }
    s
}

fn cube_off() -> String {
    let mut s = String::from("OFF\n24 6 0\n");
    for p in cube_corners() {
        s += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    for f in 0..6 {
        s += &format!("4 {} {} {} {}\n", 4 * f, 4 * f + 1, 4 * f + 2, 4 * f + 3);
    }
    s
}

fn assert_closed_cube(m: &Mesh) {
    assert_eq!(m.positions().len(), 8);
    assert_eq!(m.triangles().len(), 12);
    assert!(
        (m.signed_volume() - 1.0).abs() < 1e-12,
        "{}",
        m.signed_volume()
    );
    // Welded and closed: every undirected edge is shared by exactly two triangles.
    let mut edges = HashMap::new();
    for t in m.triangles() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    assert_eq!(edges.len(), 18);
    assert!(edges.values().all(|&n| n == 2));
}

// --- formats and paths -------------------------------------------------------------

#[test]
fn format_from_extension_ignores_case() {
    for (name, format) in [
        ("a.obj", Format::Obj),
        ("dir.v2/B.OBJ", Format::Obj),
        ("c.Off", Format::Off),
        ("d.PLY", Format::Ply),
        ("e.stl", Format::Stl),
        ("f.sTl", Format::Stl),
    ] {
        assert_eq!(
            Format::from_path(Path::new(name)).ok(),
            Some(format),
            "{name}"
        );
    }
}

#[test]
fn unknown_extension_names_file_and_choices() {
    let e = Format::from_path(Path::new("homer.vtk")).expect_err("vtk");
    assert!(matches!(e, ReadError::UnknownExtension { .. }));
    assert_eq!(
        e.to_string(),
        "homer.vtk: unknown mesh format \".vtk\" (expected .obj, .off, .ply, .stl, .glb or .gltf, or .xyz or .pts for points)"
    );
    let e = Format::from_path(Path::new("homer")).expect_err("none");
    assert_eq!(
        e.to_string(),
        "homer: no file extension to tell the mesh format (expected .obj, .off, .ply, .stl, .glb or .gltf, or .xyz or .pts for points)"
    );
    // read_mesh refuses before touching the disk.
    assert!(matches!(
        read_mesh(Path::new("does/not/exist.vtk")),
        Err(ReadError::UnknownExtension { .. })
    ));
}

#[test]
fn missing_file_is_an_io_error_without_os_error_noise() {
    let dir = TempDir::new("missing");
    let path = dir.path("missing.off");
    let e = read_mesh(&path).expect_err("missing");
    assert!(matches!(e, ReadError::Io { .. }));
    assert_eq!(
        e.to_string(),
        format!(
            "{}: cannot read file: No such file or directory",
            path.display()
        )
    );
}

// --- round trips -------------------------------------------------------------------

#[test]
fn text_and_ply_round_trips_are_bit_identical() {
    let original = awkward_mesh();
    for format in [Format::Obj, Format::Off, Format::Ply] {
        let bytes = encode_mesh(&original, format);
        let back = parse_mesh(&bytes, format).expect("parse own output");
        assert_eq!(bits(&back), bits(&original), "{format:?}");
        assert_eq!(back.triangles(), original.triangles(), "{format:?}");
    }
}

#[test]
fn stl_round_trip_keeps_f32_exact_meshes() {
    let original = tetrahedron();
    let bytes = encode_mesh(&original, Format::Stl);
    assert_eq!(bytes.len(), 84 + 50 * 4);
    assert!(!bytes.starts_with(b"solid"));
    let back = parse_mesh(&bytes, Format::Stl).expect("parse own output");
    assert_eq!(back, original);
}

#[test]
fn stl_saturates_coordinates_beyond_f32() {
    let m = mesh(
        vec![[1e45, 0.0, 0.0], [0.0, -1e45, 0.0], [0.0, 0.0, 1.0]],
        vec![[0, 1, 2]],
    );
    let back = parse_mesh(&encode_mesh(&m, Format::Stl), Format::Stl).expect("readable");
    let max = f64::from(f32::MAX);
    assert_eq!(
        back.positions(),
        [[max, 0.0, 0.0], [0.0, -max, 0.0], [0.0, 0.0, 1.0]]
    );
}

#[test]
fn stl_normals_are_unit_and_outward() {
    let bytes = encode_mesh(&tetrahedron(), Format::Stl);
    // First triangle (0, 1, 2) lies in z = 0 and winds counter-clockwise seen from +z.
    let normal: Vec<f32> = (0..3)
        .map(|k| {
            let at = 84 + 4 * k;
            f32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
        })
        .collect();
    assert_eq!(normal, [0.0, 0.0, 1.0]);
}

#[test]
fn point_clouds_round_trip_where_the_format_can_hold_them() {
    let cloud = mesh(vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], vec![]);
    for format in [Format::Obj, Format::Off, Format::Ply] {
        let back = parse_mesh(&encode_mesh(&cloud, format), format).expect("cloud");
        assert_eq!(back, cloud, "{format:?}");
        assert!(back.is_point_cloud());
    }
    // STL has no way to store a lone vertex.
    assert_eq!(
        parse_mesh(&encode_mesh(&cloud, Format::Stl), Format::Stl),
        Err(ParseError::Empty)
    );
}

#[test]
fn encoding_is_deterministic_and_stable() {
    let m = awkward_mesh();
    for format in ALL {
        let first = encode_mesh(&m, format);
        assert_eq!(first, encode_mesh(&m, format), "{format:?}");
        // Reading back and writing again gives the same bytes: nothing drifts.
        let back = parse_mesh(&first, format).expect("parse");
        assert_eq!(encode_mesh(&back, format), first, "{format:?}");
    }
}

#[test]
fn writers_produce_the_documented_layouts() {
    let m = mesh(
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.5, 0.0]],
        vec![[0, 1, 2]],
    );
    assert_eq!(
        String::from_utf8(encode_mesh(&m, Format::Obj)).expect("utf8"),
        "v 0 0 0\nv 1 0 0\nv 0 1.5 0\nf 1 2 3\n"
    );
    assert_eq!(
        String::from_utf8(encode_mesh(&m, Format::Off)).expect("utf8"),
        "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1.5 0\n3 0 1 2\n"
    );
    let ply = encode_mesh(&m, Format::Ply);
    let header = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n\
                  property double x\nproperty double y\nproperty double z\n\
                  element face 1\nproperty list uchar int vertex_indices\nend_header\n";
    assert!(ply.starts_with(header.as_bytes()));
    assert_eq!(ply.len(), header.len() + 3 * 24 + 13);
    assert_eq!(
        ply[header.len() + 72..],
        [3, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0]
    );
}

#[test]
fn numbers_use_exponents_only_at_the_extremes() {
    let mut s = String::new();
    for x in [0.0, -0.0, 0.5, 1e-5, 123.25, 1e15, 1e16, 2.5e-7, 1e300] {
        push_number(&mut s, x);
        s.push(' ');
    }
    assert_eq!(
        s,
        "0 -0 0.5 0.00001 123.25 1000000000000000 1e16 2.5e-7 1e300 "
    );
}

#[test]
fn write_and_read_through_files() {
    let dir = TempDir::new("files");
    let original = awkward_mesh();
    for name in ["m.obj", "m.OFF", "m.ply"] {
        let path = dir.path(name);
        write_mesh(&path, &original).expect("write");
        let back = read_mesh(&path).expect("read");
        assert_eq!(bits(&back), bits(&original), "{name}");
        assert_eq!(back.triangles(), original.triangles(), "{name}");
    }
    let path = dir.path("m.stl");
    write_mesh(&path, &tetrahedron()).expect("write stl");
    assert_eq!(read_mesh(&path).expect("read stl"), tetrahedron());
    assert_eq!(dir.names(), ["m.OFF", "m.obj", "m.ply", "m.stl"]);

    let e = write_mesh(&dir.path("m.vtk"), &original).expect_err("vtk");
    assert!(matches!(e, WriteError::UnknownExtension { .. }));
    assert!(e.to_string().ends_with(
        "m.vtk: unknown mesh format \".vtk\" (expected .obj, .off, .ply, .stl, .glb or .gltf)"
    ));
    assert!(!dir.path("m.vtk").exists());
}

#[test]
fn points_as_text_ignore_extra_columns_and_comments() {
    let text = b"# a scan\n1 2 3 0 0 1 255 0 0\n\n  4.5 -6 7e-1 # after\r\n-0 8 9\n";
    let cloud = parse_mesh(text, Format::Xyz).expect("points");
    assert!(cloud.is_point_cloud());
    assert_eq!(
        cloud.positions(),
        [[1.0, 2.0, 3.0], [4.5, -6.0, 0.7], [-0.0, 8.0, 9.0]]
    );
    assert_eq!(
        Format::from_path(Path::new("a.PTS")).ok(),
        Some(Format::Xyz)
    );
    assert!(!Format::Xyz.has_faces());
    // Written and read back bit for bit, without faces.
    let back = parse_mesh(&encode_mesh(&cloud, Format::Xyz), Format::Xyz).unwrap();
    assert_eq!(bits(&back), bits(&cloud));
    let e = parse_mesh(b"1 2 3\n4 5\n", Format::Xyz).expect_err("short line");
    assert!(e.to_string().starts_with("line 2: "), "{e}");
    assert_eq!(
        parse_mesh(b"# nothing\n", Format::Xyz),
        Err(ParseError::Empty)
    );
}

#[test]
fn reading_leaves_the_file_untouched() {
    let dir = TempDir::new("untouched");
    let path = dir.path("cube.obj");
    fs::write(&path, cube_obj()).expect("write");
    let before = fs::metadata(&path).expect("meta");
    let bytes = fs::read(&path).expect("read");
    read_mesh(&path).expect("parse");
    let after = fs::metadata(&path).expect("meta");
    assert_eq!(fs::read(&path).expect("read"), bytes);
    assert_eq!(before.modified().ok(), after.modified().ok());
    assert_eq!(before.permissions(), after.permissions());
    assert_eq!(dir.names(), ["cube.obj"]);
}

// --- write_atomic ------------------------------------------------------------------

#[test]
fn write_atomic_creates_and_replaces_without_leftovers() {
    let dir = TempDir::new("atomic");
    let path = dir.path("out.json");
    write_atomic(&path, b"first").expect("create");
    assert_eq!(fs::read(&path).expect("read"), b"first");
    write_atomic(&path, b"second, longer").expect("replace");
    assert_eq!(fs::read(&path).expect("read"), b"second, longer");
    write_atomic(&path, b"").expect("empty");
    assert_eq!(fs::read(&path).expect("read"), b"");
    assert_eq!(dir.names(), ["out.json"]);
}

#[test]
fn write_atomic_failures_leave_nothing_behind() {
    let dir = TempDir::new("atomic-fail");
    // The directory does not exist: the temporary file cannot even be created.
    let e = write_atomic(&dir.path("nope/out.obj"), b"x").expect_err("no dir");
    assert!(matches!(e, WriteError::Io { .. }));
    assert!(
        e.to_string()
            .contains("cannot create a temporary file beside it"),
        "{e}"
    );

    // The target is a non-empty directory: the rename fails after the temporary file was
    // written, and that file must be cleaned up.
    let target = dir.path("taken");
    fs::create_dir(&target).expect("mkdir");
    fs::write(target.join("inner"), b"keep").expect("inner");
    let e = write_atomic(&target, b"data").expect_err("dir target");
    assert!(e.to_string().contains("cannot replace it"), "{e}");
    assert_eq!(dir.names(), ["taken"]);
    assert_eq!(fs::read(target.join("inner")).expect("inner"), b"keep");

    let e = write_atomic(Path::new("/"), b"x").expect_err("root");
    assert!(matches!(e, WriteError::Io { .. }));
}

#[test]
fn write_atomic_from_many_threads_ends_with_one_whole_file() {
    let dir = TempDir::new("atomic-threads");
    let path = dir.path("shared.txt");
    std::thread::scope(|s| {
        for i in 0..8u8 {
            let path = &path;
            s.spawn(move || {
                let body = vec![b'a' + i; 10_000];
                write_atomic(path, &body).expect("write");
            });
        }
    });
    let body = fs::read(&path).expect("read");
    assert_eq!(body.len(), 10_000);
    assert!(body.iter().all(|&b| b == body[0]));
    assert_eq!(dir.names(), ["shared.txt"]);
}

// --- welding -----------------------------------------------------------------------

#[test]
fn cube_of_separate_quads_welds_to_eight_vertices() {
    for (text, format) in [(cube_obj(), Format::Obj), (cube_off(), Format::Off)] {
        let m = parse(&text, format).expect("cube");
        assert_closed_cube(&m);
        // First occurrence order: the first quad's corners come first.
        assert_eq!(m.positions()[..4], cube_corners()[..4]);
    }
    // The same cube as an STL soup of 12 triangles with 36 corners.
    let soup = Mesh::new(
        cube_corners(),
        (0..6u32)
            .flat_map(|f| [[4 * f, 4 * f + 1, 4 * f + 2], [4 * f, 4 * f + 2, 4 * f + 3]])
            .collect(),
    )
    .expect("soup");
    let stl = encode_mesh(&soup, Format::Stl);
    assert_closed_cube(&parse_mesh(&stl, Format::Stl).expect("stl cube"));
}

#[test]
fn signed_zeros_weld_and_degenerate_triangles_are_dropped_and_counted() {
    let text = "OFF\n5 7 0\n0 0 0\n-0 0 -0\n1 0 0\n0 1 0\n1 0 0\n\
                3 0 2 3\n3 1 2 3\n3 0 1 3\n3 4 3 1\n3 0 3 1\n3 2 4 3\n3 3 2 4\n";
    let parsed = parse_counted(text.as_bytes(), Format::Off, None).expect("parse");
    // Vertex 1 is vertex 0 with signed zeros, vertex 4 repeats vertex 2.
    assert_eq!(
        parsed.mesh.positions(),
        [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    );
    assert_eq!(parsed.mesh.positions()[0][2].to_bits(), 0.0f64.to_bits());
    // Kept: (0,1,2), (0,1,2), (1,2,0). Dropped, one for each pair of corners that can
    // coincide: (0,0,2), (0,2,0), (1,1,2), (2,1,1).
    assert_eq!(parsed.mesh.triangles(), [[0, 1, 2], [0, 1, 2], [1, 2, 0]]);
    assert_eq!(parsed.dropped, 4);

    // A face that repeats an index in the file is dropped the same way.
    let parsed = parse_counted(
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 1 2\nf 1 2 3\n",
        Format::Obj,
        None,
    )
    .expect("parse");
    assert_eq!(parsed.mesh.triangles(), [[0, 1, 2]]);
    assert_eq!(parsed.dropped, 1);
}

#[test]
fn welding_keeps_first_occurrence_order() {
    let text = "v 3 3 3\nv 1 1 1\nv 3 3 3\nv 2 2 2\nv 1 1 1\nf 1 2 4\nf 3 5 4\n";
    let m = parse(text, Format::Obj).expect("parse");
    assert_eq!(m.positions(), [[3.0; 3], [1.0; 3], [2.0; 3]]);
    assert_eq!(m.triangles(), [[0, 1, 2], [0, 1, 2]]);
}

// --- OBJ ---------------------------------------------------------------------------

#[test]
fn obj_faces_with_slashes_negative_indices_and_ignored_statements() {
    let text = "# comment\r\nmtllib a.mtl\r\no thing\r\ng group\r\ns 1\r\nusemtl red\r\n\
                v 0 0 0 1.0\r\nv 1 0 0 0.5 0.5 0.5\r\nv 1 1 0\r\nv 0 1 0 # trailing\r\n\
                vt 0 0\r\nvt 1 0\r\nvn 0 0 1\r\nvp 0.5\r\nl 1 2\r\np 3\r\n\
                f 1/1 2/2/1 3//1 4\r\nf -4/1/1 -2//1 -1/2\r\n\
                v 5 5 5\r\nf -1 -4 -5\r\n";
    let m = parse(text, Format::Obj).expect("parse");
    assert_eq!(m.positions().len(), 5);
    assert_eq!(m.positions()[3], [0.0, 1.0, 0.0]);
    assert_eq!(m.triangles(), [[0, 1, 2], [0, 2, 3], [0, 2, 3], [4, 1, 0]]);
}

#[test]
fn obj_polygons_are_fan_triangulated_and_forward_references_allowed() {
    let m = parse(
        "f 1 2 3 4 5\nv 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 1 0\n",
        Format::Obj,
    )
    .expect("parse");
    assert_eq!(m.triangles(), [[0, 1, 2], [0, 2, 3], [0, 3, 4]]);
}

#[test]
fn obj_vertices_without_faces_are_a_point_cloud() {
    let m = parse("v 1 2 3\nv 4 5 6\nvn 0 0 1\n", Format::Obj).expect("cloud");
    assert!(m.is_point_cloud());
    assert_eq!(m.positions().len(), 2);
}

#[test]
fn obj_errors() {
    let v3 = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    let cases: [(String, &str); 9] = [
        (
            "v 1 2\n".into(),
            "x.obj: line 1: expected 3 coordinates, found 2",
        ),
        (
            "v 1 two 3\n".into(),
            "x.obj: line 1: invalid number \"two\"",
        ),
        (
            format!("{v3}f 1 2\n"),
            "x.obj: line 4: face 0 has 2 vertices (need at least 3)",
        ),
        (
            format!("{v3}f 1 x 3\n"),
            "x.obj: line 4: invalid integer \"x\"",
        ),
        (
            format!("{v3}f 0 1 2\n"),
            "x.obj: line 4: face 0 uses vertex index 0 (OBJ indices start at 1)",
        ),
        (
            format!("{v3}f -1 -2 -4\n"),
            "x.obj: line 4: face 0 uses relative vertex index -4 but only 3 vertices \
             precede it",
        ),
        (
            format!("{v3}f 1 2 3\nf 1 99 3\nf 1 2 4\n"),
            "x.obj: line 5: face 1 refers to vertex 99 but the file has 3 vertices",
        ),
        (
            "v 0 0 0\nv 1 NaN 0\n".into(),
            "x.obj: line 2: vertex 1 has a non-finite coordinate (NaN)",
        ),
        (
            "# nothing here\ng empty\n".into(),
            "x.obj: the file holds no vertices",
        ),
    ];
    for (text, expected) in cases {
        assert_eq!(
            message(parse(&text, Format::Obj), "x.obj"),
            expected,
            "{text:?}"
        );
    }
    // One past the last vertex is the first index out of range.
    assert!(matches!(
        parse(&format!("{v3}f 1 2 4\n"), Format::Obj),
        Err(ParseError::IndexOutOfRange {
            vertex: 4,
            count: 3,
            ..
        })
    ));
    parse(&format!("{v3}f 1 2 3\n"), Format::Obj).expect("last vertex is in range");
    let e = parse("v 1e999 0 0\n", Format::Obj).expect_err("overflow");
    assert!(matches!(e, ParseError::NonFinite { value, .. } if value == f64::INFINITY));
    let e = parse("v 0 0 0\nf 1 1 99999999999999999999\n", Format::Obj).expect_err("big");
    assert!(matches!(e, ParseError::Syntax { line: Some(2), .. }));
    let e = parse(&format!("{v3}f 1 2 -9223372036854775808\n"), Format::Obj).expect_err("min");
    assert!(matches!(e, ParseError::Syntax { line: Some(4), .. }));
}

// --- OFF ---------------------------------------------------------------------------

#[test]
fn off_header_variants_comments_and_colours() {
    let expected = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    let texts = [
        "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n",
        "OFF 4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n",
        "# leading comment\n\nOFF # header\n# between\n4 1\n0 0 0\n\n1 0 0 # c\n1 1 0\n\
         0 1 0\n# faces\n4 0 1 2 3 255 0 0\n",
        "COFF\r\n4 1 0\r\n0 0 0 255 0 0 255\r\n1 0 0 0 255 0 255\r\n1 1 0 0 0 255 255\r\n\
         0 1 0 9 9 9 255\r\n4 0 1 2 3\r\n",
        "NOFF\n4 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n1 1 0 0 0 1\n0 1 0 0 0 1\n4 0 1 2 3\n",
        "\u{feff}STOFF\n4 1 0\n0 0 0 0 0\n1 0 0 1 0\n1 1 0 1 1\n0 1 0 0 1\n4 0 1 2 3\n",
    ];
    for text in texts {
        let m = parse(text, Format::Off).unwrap_or_else(|e| panic!("{text:?}: {e}"));
        assert_eq!(m.positions(), expected, "{text:?}");
        assert_eq!(m.triangles(), [[0, 1, 2], [0, 2, 3]], "{text:?}");
    }
    let cloud = parse("OFF\n2 0 0\n1 2 3\n4 5 6\n", Format::Off).expect("cloud");
    assert!(cloud.is_point_cloud());
}

#[test]
fn off_errors() {
    let head = "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n";
    let cases: [(String, &str); 11] = [
        (
            "PLY\n3 1 0\n".into(),
            "bad.off: line 1: expected the OFF header, found \"PLY\"",
        ),
        (
            "OFF\n".into(),
            "bad.off: the file ends before the vertex and face counts",
        ),
        (
            "OFF\n3\n".into(),
            "bad.off: the file ends before the vertex and face counts",
        ),
        (
            "OFF\n-3 1 0\n".into(),
            "bad.off: line 2: invalid vertex count \"-3\"",
        ),
        (
            "OFF BINARY\n".into(),
            "bad.off: line 1: binary OFF is not supported; convert the file to text OFF, \
             OBJ or PLY",
        ),
        (
            "# a\n# b\nOFF\n# c\n4 1 0\n0 0 0\n0 1\n".into(),
            "bad.off: the header promises 4 vertices but the file ends after 1 and 2 \
             coordinate(s) of the next",
        ),
        (
            "OFF\n3 1 0\n0 0 0\n1 0 0\n".into(),
            "bad.off: the header promises 3 vertices but the file ends after 2",
        ),
        (
            format!("{head}1 0 0\n3 0 1 2\n"),
            "bad.off: the header promises 4 faces but the file ends after 1",
        ),
        (
            format!("{head}1 0 0\n3 0 1 2\n3 0 1 2\n2 0 1\n"),
            "bad.off: line 9: face 2 has 2 vertices (need at least 3)",
        ),
        (
            format!("{head}1 0 0\n4 0 1 2\n"),
            "bad.off: the file ends in face 0, which should list 4 vertex indices but has 3",
        ),
        ("OFF\n0 0 0\n".into(), "bad.off: the file holds no vertices"),
    ];
    for (text, expected) in cases {
        assert_eq!(
            message(parse(&text, Format::Off), "bad.off"),
            expected,
            "{text:?}"
        );
    }

    let mut text = String::from("OFF\n10 4 0\n");
    text += &"1 2 3\n".repeat(10);
    text += "3 0 1 2\n3 0 1 2\n3 0 1 2\n3 0 1 99\n";
    assert_eq!(
        message(parse(&text, Format::Off), "x.off"),
        "x.off: line 16: face 3 refers to vertex 99 but the file has 10 vertices"
    );
    assert!(matches!(
        parse(&format!("{head}1 0 0\n3 0 -1 2\n"), Format::Off),
        Err(ParseError::IndexOutOfRange {
            vertex: -1,
            count: 4,
            ..
        })
    ));
    assert!(matches!(
        parse("OFF\n2 0 0\n0 0 0\ninf 0 0\n", Format::Off),
        Err(ParseError::NonFinite {
            line: Some(4),
            vertex: 1,
            ..
        })
    ));
}

// --- PLY ---------------------------------------------------------------------------

/// A header exercising everything a reader must skip: a list property and odd scalar
/// types on the vertices, an element with lists between vertices and faces, and extra
/// properties around the face list.
fn ply_header(format: &str) -> String {
    format!(
        "ply\nformat {format} 1.0\ncomment made by hand\nobj_info test\n\
         element vertex 4\nproperty list uchar float junk\nproperty short z\n\
         property float32 y\nproperty uchar flags\nproperty double x\n\
         element material 2\nproperty uchar r\nproperty float shine\n\
         element edge 2\nproperty list uint int pair\nproperty int8 weight\n\
         element face 2\nproperty uchar red\nproperty list uint8 uint32 vertex_index\n\
         property list uchar float texcoord\nelement empty 0\nend_header\n"
    )
}

const PLY_POSITIONS: [[f64; 3]; 4] = [
    [0.1, 0.5, -2.0],
    [1.25, 0.25, 3.0],
    [-7.0, 1.5, 0.0],
    [2.0, -0.75, 1.0],
];

/// Vertex records as (junk list, z, y, flags, x).
fn ply_vertex_records() -> Vec<(Vec<f32>, i16, f32, u8, f64)> {
    PLY_POSITIONS
        .iter()
        .enumerate()
        .map(|(i, p)| (vec![9.5; i], p[2] as i16, p[1] as f32, i as u8, p[0]))
        .collect()
}

fn ply_binary(big_endian: bool) -> Vec<u8> {
    let format = if big_endian {
        "binary_big_endian"
    } else {
        "binary_little_endian"
    };
    let mut out = ply_header(format).into_bytes();
    fn put<const N: usize>(out: &mut Vec<u8>, mut le: [u8; N], big_endian: bool) {
        if big_endian {
            le.reverse();
        }
        out.extend_from_slice(&le);
    }
    let b = big_endian;
    for (junk, z, y, flags, x) in ply_vertex_records() {
        out.push(junk.len() as u8);
        for j in junk {
            put(&mut out, j.to_le_bytes(), b);
        }
        put(&mut out, z.to_le_bytes(), b);
        put(&mut out, y.to_le_bytes(), b);
        out.push(flags);
        put(&mut out, x.to_le_bytes(), b);
    }
    for (r, shine) in [(1u8, 0.5f32), (2, 0.25)] {
        out.push(r);
        put(&mut out, shine.to_le_bytes(), b);
    }
    for pair in [[0i32, 1], [2, 3]] {
        put(&mut out, 2u32.to_le_bytes(), b);
        for v in pair {
            put(&mut out, v.to_le_bytes(), b);
        }
        out.push(0xff);
    }
    for (red, face, texcoords) in [(7u8, vec![0u32, 1, 2, 3], 0u8), (8, vec![3, 1, 0], 2)] {
        out.push(red);
        out.push(face.len() as u8);
        for v in face {
            put(&mut out, v.to_le_bytes(), b);
        }
        out.push(texcoords);
        for _ in 0..texcoords {
            put(&mut out, 0.5f32.to_le_bytes(), b);
        }
    }
    out
}

fn ply_ascii() -> String {
    let mut out = ply_header("ascii");
    for (junk, z, y, flags, x) in ply_vertex_records() {
        out += &format!("{}", junk.len());
        for j in junk {
            out += &format!(" {j}");
        }
        out += &format!(" {z} {y} {flags} {x}\n");
    }
    // Elements need not sit one per line.
    out += "1 0.5\n2 0.25\n";
    out += "2 0 1 -1\n2 2 3\n-1\n";
    out += "7 4 0 1 2 3 0\n8 3 3 1 0 2 0.5 0.5\n";
    out
}

fn assert_ply_sample(m: &Mesh) {
    assert_eq!(m.positions(), PLY_POSITIONS);
    assert_eq!(m.triangles(), [[0, 1, 2], [0, 2, 3], [3, 1, 0]]);
}

#[test]
fn ply_skips_extra_properties_lists_and_elements_in_every_encoding() {
    assert_ply_sample(&parse(&ply_ascii(), Format::Ply).expect("ascii"));
    assert_ply_sample(&parse_mesh(&ply_binary(false), Format::Ply).expect("little"));
    assert_ply_sample(&parse_mesh(&ply_binary(true), Format::Ply).expect("big"));
}

#[test]
fn ply_big_endian_float_coordinates_and_int16_indices() {
    let mut bytes = b"ply\r\nformat binary_big_endian 1.0\r\nelement vertex 3\r\n\
        property float x\r\nproperty float y\r\nproperty float z\r\nelement face 1\r\n\
        property list int16 int16 vertex_indices\r\nend_header\r\n"
        .to_vec();
    for p in [[1.5f32, 0.0, 0.0], [0.0, 2.5, 0.0], [0.0, 0.0, -3.5]] {
        for c in p {
            bytes.extend_from_slice(&c.to_be_bytes());
        }
    }
    for v in [3i16, 2, 1, 0] {
        bytes.extend_from_slice(&v.to_be_bytes());
    }
    let m = parse_mesh(&bytes, Format::Ply).expect("big endian");
    assert_eq!(
        m.positions(),
        [[1.5, 0.0, 0.0], [0.0, 2.5, 0.0], [0.0, 0.0, -3.5]]
    );
    assert_eq!(m.triangles(), [[2, 1, 0]]);
}

#[test]
fn ply_without_faces_is_a_point_cloud() {
    let text = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n\
                property float y\nproperty float z\nend_header\n1 2 3\n4 5 6\n";
    assert!(parse(text, Format::Ply).expect("cloud").is_point_cloud());
}

#[test]
fn ply_truncated_binary_bodies() {
    let mut bytes = b"ply\nformat binary_little_endian 1.0\nelement vertex 100\n\
        property float x\nproperty float y\nproperty float z\nend_header\n"
        .to_vec();
    bytes.extend_from_slice(&[0; 16]);
    assert_eq!(
        message(parse_mesh(&bytes, Format::Ply), "x.ply"),
        "x.ply: truncated binary body: expected 1200 bytes of vertex data, found 16"
    );

    // Cut inside the face element: the list sizes are only known while reading.
    let full = ply_binary(false);
    let e = parse_mesh(&full[..full.len() - 5], Format::Ply).expect_err("cut");
    assert!(
        matches!(&e, ParseError::Truncated { what, expected, found }
            if what == "face data" && expected > found),
        "{e}"
    );

    // A header promising billions of vertices must fail fast, not allocate.
    let mut huge = b"ply\nformat binary_big_endian 1.0\nelement vertex 4000000000\n\
        property list uchar uchar junk\nproperty uchar x\nproperty uchar y\n\
        property uchar z\nend_header\n"
        .to_vec();
    huge.extend_from_slice(&[0; 64]);
    let e = parse_mesh(&huge, Format::Ply).expect_err("huge");
    assert!(e.to_string().contains("vertex data"), "{e}");
}

#[test]
fn ply_errors() {
    let vertex = "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n";
    let ascii = format!("ply\nformat ascii 1.0\n{vertex}");
    let faces = "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
    let body = "0 0 0\n1 0 0\n0 1 0\n";
    let cases: [(String, &str); 13] = [
        (
            "OFF\n3 1 0\n".into(),
            "x.ply: line 1: not a PLY file: the first line must be \"ply\"",
        ),
        (
            "ply\nformat ascii 1.0\nelement vertex 1\n".into(),
            "x.ply: the header has no end_header line",
        ),
        (
            format!("ply\n{vertex}end_header\n"),
            "x.ply: the header has no format line",
        ),
        (
            "ply\nformat utf8 1.0\nend_header\n".into(),
            "x.ply: line 2: unknown PLY format \"utf8\" (expected ascii, \
             binary_little_endian or binary_big_endian)",
        ),
        (
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\n".into(),
            "x.ply: line 4: unknown property type \"float128\"",
        ),
        (
            "ply\nformat ascii 1.0\nproperty float x\n".into(),
            "x.ply: line 3: a property comes before any element",
        ),
        (
            "ply\nformat ascii 1.0\nelemnt vertex 1\n".into(),
            "x.ply: line 3: unknown header keyword \"elemnt\"",
        ),
        (
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
             end_header\n1 2\n"
                .into(),
            "x.ply: the vertex element has no \"z\" property",
        ),
        (
            format!("{ascii}element face 1\nproperty list uchar int other\nend_header\n"),
            "x.ply: the face element has no vertex_indices list",
        ),
        (
            format!("{ascii}{faces}{body}2 0 1\n"),
            "x.ply: line 13: face 0 has 2 vertices (need at least 3)",
        ),
        (
            format!("{ascii}{faces}{body}3 0 1 7\n"),
            "x.ply: line 13: face 0 refers to vertex 7 but the file has 3 vertices",
        ),
        (
            format!("{ascii}{faces}0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n"),
            "x.ply: line 11: vertex 1 has a non-finite coordinate (NaN)",
        ),
        (
            format!("{ascii}{faces}{body}3 0 1\n"),
            "x.ply: the file ends inside face 0",
        ),
    ];
    for (text, expected) in cases {
        assert_eq!(
            message(parse(&text, Format::Ply), "x.ply"),
            expected,
            "{text:?}"
        );
    }
    let empty = "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\n\
                 property float y\nproperty float z\nend_header\n";
    assert_eq!(parse(empty, Format::Ply), Err(ParseError::Empty));
    assert!(matches!(
        parse(&format!("{ascii}{faces}{body}3 0 1.5 2\n"), Format::Ply),
        Err(ParseError::Syntax { line: Some(13), .. })
    ));
    assert!(matches!(
        parse(&format!("{ascii}{faces}{body}-3 0 1 2\n"), Format::Ply),
        Err(ParseError::Syntax { line: Some(13), .. })
    ));

    // The same checks in a binary body, where there is no line to report.
    let mut bin = format!("ply\nformat binary_little_endian 1.0\n{vertex}{faces}").into_bytes();
    for c in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, f32::NAN, 0.0] {
        bin.extend_from_slice(&c.to_le_bytes());
    }
    bin.push(3);
    for v in [0i32, 1, 2] {
        bin.extend_from_slice(&v.to_le_bytes());
    }
    assert!(matches!(
        parse_mesh(&bin, Format::Ply),
        Err(ParseError::NonFinite {
            line: None,
            vertex: 2,
            ..
        })
    ));
    let nan_at = bin.len() - 13 - 8;
    bin[nan_at..nan_at + 4].copy_from_slice(&1.0f32.to_le_bytes());
    parse_mesh(&bin, Format::Ply).expect("valid once the NaN is gone");
    let last = bin.len() - 4;
    bin[last..].copy_from_slice(&(-5i32).to_le_bytes());
    assert_eq!(
        message(parse_mesh(&bin, Format::Ply), "x.ply"),
        "x.ply: face 0 refers to vertex -5 but the file has 3 vertices"
    );
}

// --- STL ---------------------------------------------------------------------------

fn binary_stl(header: &[u8], triangles: &[[[f32; 3]; 3]]) -> Vec<u8> {
    let mut out = header.to_vec();
    out.resize(80, 0);
    out.extend_from_slice(&(triangles.len() as u32).to_le_bytes());
    for t in triangles {
        out.extend_from_slice(&[0; 12]);
        for c in t.iter().flatten() {
            out.extend_from_slice(&c.to_le_bytes());
        }
        out.extend_from_slice(&[0, 0]);
    }
    out
}

const TRIANGLES: [[[f32; 3]; 3]; 2] = [
    [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
    [[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
];

#[test]
fn binary_stl_whose_header_starts_with_solid() {
    let bytes = binary_stl(b"solid but actually binary", &TRIANGLES);
    let m = parse_mesh(&bytes, Format::Stl).expect("binary");
    assert_eq!(m.positions().len(), 4);
    assert_eq!(m.triangles(), [[0, 1, 2], [1, 3, 2]]);

    // Cut short, it cannot be taken for ASCII either: the size is what is wrong.
    let e = parse_mesh(&bytes[..bytes.len() - 1], Format::Stl).expect_err("cut");
    assert_eq!(
        e,
        ParseError::Truncated {
            what: "triangle data".into(),
            expected: 100,
            found: 99
        }
    );
}

#[test]
fn ascii_stl_with_several_solids_crlf_and_upper_case() {
    let text = "solid first part\r\n  facet normal 0 0 1\r\n    outer loop\r\n\
                \x20     vertex 0 0 0\r\n      vertex 1 0 0\r\n      vertex 0 1 0\r\n\
                \x20   endloop\r\n  endfacet\r\nendsolid first part\r\n\
                SOLID second\nFACET NORMAL 0 0 0\nOUTER LOOP\nVERTEX 1 0 0\nVERTEX 1 1 0\n\
                VERTEX 0 1 0\nENDLOOP\nENDFACET\nENDSOLID\n";
    let m = parse(text, Format::Stl).expect("ascii");
    assert_eq!(
        m.positions(),
        [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0]
        ]
    );
    assert_eq!(m.triangles(), [[0, 1, 2], [1, 3, 2]]);
    // Coordinates keep their full decimal precision rather than being rounded to f32.
    let m = parse(
        "solid\nfacet normal 0 0 1\nouter loop\nvertex 0.1 0 0\nvertex 1 0 0\n\
         vertex 0 1 0\nendloop\nendfacet\nendsolid\n",
        Format::Stl,
    )
    .expect("precise");
    assert_eq!(m.positions()[0][0], 0.1);
}

#[test]
fn stl_errors() {
    let facet = |body: &str| format!("solid s\nfacet normal 0 0 1\nouter loop\n{body}");
    let cases: [(String, &str); 7] = [
        (
            facet("vertex 0 0\n"),
            "x.stl: line 4: expected 3 coordinates, found 2",
        ),
        (
            facet("vertex 0 0 0\nvertex 1 0 0\nendloop\n"),
            "x.stl: line 6: the loop has 2 vertices (need at least 3)",
        ),
        (
            facet("vertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"),
            "x.stl: line 7: the file ends inside an outer loop",
        ),
        (
            "solid s\nfacet normal 0 0 1\nvertex 0 0 0\n".into(),
            "x.stl: line 3: \"vertex\" outside an outer loop",
        ),
        (
            facet("vertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nbogus\n"),
            "x.stl: line 9: unexpected \"bogus\" in ASCII STL",
        ),
        (
            facet("vertex 0 0 0\nvertex 1 0 0\nvertex 0 inf 0\nendloop\n"),
            "x.stl: line 6: vertex 2 has a non-finite coordinate (inf)",
        ),
        (
            "solid empty\nendsolid empty\n".into(),
            "x.stl: the file holds no vertices",
        ),
    ];
    for (text, expected) in cases {
        assert_eq!(
            message(parse(&text, Format::Stl), "x.stl"),
            expected,
            "{text:?}"
        );
    }

    assert_eq!(
        message(
            parse_mesh(&binary_stl(b"nothing", &[]), Format::Stl),
            "x.stl"
        ),
        "x.stl: the file holds no vertices"
    );
    let full = binary_stl(b"binary", &TRIANGLES);
    assert_eq!(
        message(parse_mesh(&full[..60], Format::Stl), "x.stl"),
        "x.stl: truncated binary body: expected 84 bytes of STL header and triangle count, \
         found 60"
    );
    assert_eq!(
        message(parse_mesh(&full[..120], Format::Stl), "x.stl"),
        "x.stl: truncated binary body: expected 100 bytes of triangle data, found 36"
    );
    let mut long = full.clone();
    long.push(0);
    assert!(matches!(
        parse_mesh(&long, Format::Stl),
        Err(ParseError::Syntax { line: None, .. })
    ));
    let mut nan = full;
    let at = 84 + 50 + 12 + 12 + 4;
    nan[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    assert!(matches!(
        parse_mesh(&nan, Format::Stl),
        Err(ParseError::NonFinite {
            line: None,
            vertex: 4,
            ..
        })
    ));
    // A count near u32::MAX in a tiny file is a size error, found without allocating.
    let mut huge = binary_stl(b"", &TRIANGLES);
    huge[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(
        parse_mesh(&huge, Format::Stl),
        Err(ParseError::Truncated { .. })
    ));
}

#[test]
fn blank_input_is_empty_in_every_format() {
    for format in ALL {
        assert_eq!(
            parse_mesh(b"", format),
            Err(ParseError::Empty),
            "{format:?}"
        );
        assert_eq!(
            parse_mesh(b" \n\r\n\t", format),
            Err(ParseError::Empty),
            "{format:?}"
        );
    }
}

#[test]
fn mesh_errors_map_to_read_error_kinds() {
    let e = ParseError::from(MeshError::IndexOutOfRange {
        triangle: 3,
        vertex: 99,
        count: 10,
    });
    assert_eq!(
        e.at(Path::new("x.off")).to_string(),
        "x.off: face 3 refers to vertex 99 but the file has 10 vertices"
    );
    let e = ParseError::from(MeshError::NonFinite {
        index: 12,
        value: f64::NAN,
    });
    assert_eq!(
        e.at(Path::new("x.obj")).to_string(),
        "x.obj: vertex 12 has a non-finite coordinate (NaN)"
    );
    assert!(matches!(
        ParseError::from(MeshError::Empty).at(Path::new("x.stl")),
        ReadError::Parse {
            error: ParseError::Empty,
            ..
        }
    ));
}

// --- robustness --------------------------------------------------------------------

/// xorshift64*: deterministic, so a failure reproduces.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn samples() -> Vec<Vec<u8>> {
    let m = awkward_mesh();
    let mut samples: Vec<Vec<u8>> = ALL.iter().map(|&f| encode_mesh(&m, f)).collect();
    samples.push(cube_obj().into_bytes());
    samples.push(cube_off().into_bytes());
    samples.push(ply_ascii().into_bytes());
    samples.push(ply_binary(false));
    samples.push(ply_binary(true));
    samples.push(binary_stl(b"solid trap", &TRIANGLES));
    samples.push(
        b"solid a\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n\
          vertex 0 1 0\nendloop\nendfacet\nendsolid a\n"
            .to_vec(),
    );
    samples.push(b"v 1 2 3\nv 4 5 6\nv 7 8 9\nf -3/1/1 -2//2 -1/3\n".to_vec());
    samples
}

/// Feeds every format every input; the test passes if nothing panics (the Ok/Err
/// outcome is irrelevant).
fn feed(bytes: &[u8]) {
    for format in ALL {
        let _ = parse_mesh(bytes, format);
    }
}

#[test]
fn no_input_makes_a_reader_panic() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let samples = samples();
    for sample in &samples {
        for len in 0..=sample.len() {
            feed(&sample[..len]);
        }
        for _ in 0..300 {
            let mut bytes = sample.clone();
            for _ in 0..1 + rng.below(4) {
                let at = rng.below(bytes.len());
                match rng.below(3) {
                    0 => bytes[at] = rng.next() as u8,
                    1 => bytes[at] = b"0123456789-. \n/#e"[rng.below(17)],
                    _ => {
                        bytes.remove(at);
                    }
                }
            }
            feed(&bytes);
        }
    }
    let magics: [&[u8]; 7] = [
        b"",
        b"OFF\n",
        b"ply\nformat ascii 1.0\n",
        b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty list int int x\n",
        b"solid ",
        b"v ",
        b"f ",
    ];
    for magic in magics {
        for _ in 0..300 {
            let mut bytes = magic.to_vec();
            let n = rng.below(300);
            bytes.extend((0..n).map(|_| rng.next() as u8));
            feed(&bytes);
        }
    }
    // Random sentences over each format's vocabulary reach deeper than random bytes.
    let words: [&str; 34] = [
        "v",
        "f",
        "vt",
        "1",
        "2",
        "3",
        "-1",
        "-7",
        "0",
        "1.5",
        "nan",
        "-inf",
        "1e999",
        "1/2/3",
        "4//5",
        "/",
        "#",
        "OFF",
        "COFF",
        "ply",
        "format",
        "ascii",
        "binary_big_endian",
        "element",
        "vertex",
        "face",
        "property",
        "list",
        "uchar",
        "float",
        "x",
        "vertex_indices",
        "end_header",
        "18446744073709551616",
    ];
    let stl_words = [
        "solid", "facet", "normal", "outer", "loop", "endloop", "endfacet",
    ];
    for _ in 0..3000 {
        let mut text = String::new();
        for _ in 0..rng.below(60) {
            let word = if rng.below(5) == 0 {
                stl_words[rng.below(stl_words.len())]
            } else {
                words[rng.below(words.len())]
            };
            text += word;
            text += if rng.below(4) == 0 { "\n" } else { " " };
        }
        feed(text.as_bytes());
        feed(format!("ply\nformat ascii 1.0\n{text}").as_bytes());
    }
}

#[test]
fn lying_counts_fail_fast_without_huge_allocations() {
    let cases: [(&[u8], Format); 4] = [
        (b"OFF\n999999999999 999999999999 0\n0 0 0\n", Format::Off),
        (b"OFF\n1 1 0\n0 0 0\n999999999999 0 0 0\n", Format::Off),
        (
            b"ply\nformat ascii 1.0\nelement vertex 999999999999\nproperty float x\n\
              property float y\nproperty float z\nelement nothing 999999999999999\n\
              end_header\n0 0 0\n",
            Format::Ply,
        ),
        (
            b"ply\nformat binary_little_endian 1.0\nelement blob 999999999999999\n\
              end_header\nelement face 1\n",
            Format::Ply,
        ),
    ];
    for (bytes, format) in cases {
        let start = std::time::Instant::now();
        let _ = parse_mesh(bytes, format);
        assert!(
            start.elapsed().as_secs() < 1,
            "{}",
            String::from_utf8_lossy(bytes)
        );
    }
}

#[test]
fn weld_makes_of_arrays_what_a_file_of_them_reads_as() {
    let positions = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [-0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    let triangles = vec![[0, 2, 1], [3, 1, 4], [0, 3, 4]];
    let welded = weld(positions.clone(), triangles.clone()).unwrap();
    let mut text = String::new();
    for p in &positions {
        text += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for t in &triangles {
        text += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    let read = parse_mesh(text.as_bytes(), Format::Obj).unwrap();
    assert_eq!(welded, read);
    assert_eq!(welded.positions().len(), 4, "-0.0 and +0.0 are one vertex");
    assert_eq!(
        welded.triangles().len(),
        2,
        "the face that repeats a vertex is dropped"
    );
    let bad = weld(positions.clone(), vec![[0, 1, 9]]).unwrap_err();
    assert_eq!(
        bad.to_string(),
        "face 0 refers to vertex 9 but the file has 5 vertices"
    );
    let mut nan = positions;
    nan[2][1] = f64::NAN;
    assert_eq!(
        weld(nan, triangles).unwrap_err().to_string(),
        "vertex 2 has a non-finite coordinate (NaN)"
    );
}

// --- the files of tests/files/readers (issue 36) -------------------------------------------

/// The triangles of `mesh` by their corners' coordinates, each turned to start at its
/// smallest corner (its orientation kept), sorted: the same for the same surface whatever
/// the vertex order.
fn corner_triangles(mesh: &Mesh) -> Vec<[[f64; 3]; 3]> {
    let mut out: Vec<[[f64; 3]; 3]> = mesh
        .triangles()
        .iter()
        .map(|t| {
            let c = t.map(|v| mesh.positions()[v as usize]);
            let first = (0..3)
                .min_by(|&a, &b| c[a].partial_cmp(&c[b]).unwrap())
                .unwrap();
            [c[first], c[(first + 1) % 3], c[(first + 2) % 3]]
        })
        .collect();
    out.sort_by(|a, b| a.partial_cmp(b).unwrap());
    out
}

#[test]
fn every_reader_file_is_the_tetrahedron_it_was_written_as() {
    // Each file (written for these tests) holds the same outward tetrahedron in a form its
    // format allows and a stricter reader refused: OBJ line continuation, OFF records over
    // several lines or a header glued to its counts, PLY records sharing lines, STL in
    // several solids of mixed case.
    let tetrahedron = mesh(
        vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    );
    let expected = corner_triangles(&tetrahedron);
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/files/readers");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    names.sort();
    let formats: Vec<String> = names
        .iter()
        .map(|p| p.extension().unwrap().to_string_lossy().into_owned())
        .collect();
    for format in ["obj", "off", "ply", "stl"] {
        assert!(formats.iter().any(|f| f == format), "no .{format} file");
    }
    for path in &names {
        let m = read_mesh(path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(m.positions().len(), 4, "{}", path.display());
        assert_eq!(corner_triangles(&m), expected, "{}", path.display());
    }
}

#[test]
fn obj_line_continuation_joins_lines_and_a_comment_does_not_continue() {
    let m = parse(
        "v 0 0 0\nv 1 \\\n 0 0\nv 0 1 0 # \\\nf 1 2 \\\r\n3\n",
        Format::Obj,
    )
    .expect("joined");
    assert_eq!(m.positions().len(), 3);
    assert_eq!(m.triangles(), [[0, 1, 2]]);
    // A backslash ending the file continues onto nothing.
    let m = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 \\", Format::Obj).expect("ends");
    assert_eq!(m.triangles().len(), 1);
    // The line of an error is the line the joined record starts on.
    assert_eq!(
        message(parse("v 0 0 0\nf 1 \\\n2 x\n", Format::Obj), "x.obj"),
        "x.obj: line 2: invalid integer \"x\""
    );
}

#[test]
fn off_records_run_over_lines_and_a_header_may_be_glued_to_its_counts() {
    for text in [
        "OFF4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n",
        "OFF\n4\n1\n0 0\n0\n1 0 0\n1 1 0 0 0 0\n0 1 0\n4 0 1\n2 3 9 9 9\n",
        "COFF4 1\n0 0 0 1 1 1\n1 0 0 1 1 1\n1 1 0 1 1 1\n0 1 0 1 1 1\n4 # c\n0 1 2\n3 # d\n",
    ] {
        let m = parse(text, Format::Off).unwrap_or_else(|e| panic!("{text:?}: {e}"));
        assert_eq!(m.positions().len(), 4, "{text:?}");
        assert_eq!(m.triangles(), [[0, 1, 2], [0, 2, 3]], "{text:?}");
    }
    assert_eq!(
        message(parse("OFFx 4 1\n", Format::Off), "x.off"),
        "x.off: line 1: expected the OFF header, found \"OFFx\""
    );
    assert_eq!(
        message(parse("OFF4x 1\n", Format::Off), "x.off"),
        "x.off: line 1: invalid vertex count \"4x\""
    );
}

#[test]
fn a_coordinate_beyond_the_safe_range_is_refused_with_its_line() {
    assert_eq!(
        message(parse("v 0 0 0\nv 1e51 0 0\n", Format::Obj), "x.obj"),
        "x.obj: line 2: vertex 1 has coordinate 1e51, beyond the +-1e50 the exact checks \
         compute safely in; scale the mesh down"
    );
    // A vertex at 1e-320 beside one at 0 (the fuzz harness's find): an edge whose squared
    // length is 0.
    assert_eq!(
        message(parse("v 0 0 0\nv 0 1e-320 0\n", Format::Obj), "x.obj"),
        "x.obj: line 2: vertex 1 has coordinate 1e-320, other than 0 but under the 1e-100 the \
         exact checks compute safely at; write it as 0"
    );
    // 1e50 and 1e-100 themselves, 0, and rounding noise are taken.
    let m = parse(
        "v 1e50 -1e50 1e-100\nv 0 -0 -1.2246467991473532e-16\n",
        Format::Obj,
    )
    .expect("in range");
    assert_eq!(m.positions()[0], [1e50, -1e50, 1e-100]);
}
