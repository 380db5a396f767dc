//! Builds the thin C++ part (CGAL exact union and exact checks) behind the cxx bridge.
//!
//! CGAL translation units are slow to compile (about a minute and 2 GB each), so every bridge and
//! C++ file is listed in `rerun-if-changed`: a Rust-only edit never recompiles them. The C++ is
//! optimized (`-O3`) in every profile, because unoptimized Nef unions are far too slow to test;
//! `-O3` makes the same cages as `-O2`, a few percent sooner (docs/performance.md).

use std::path::Path;

const BRIDGE: &str = "src/ffi.rs";
const CPP_FILES: &[&str] = &[
    "cpp/union.cpp",
    "cpp/verify.cpp",
    "cpp/guard.cpp",
    "cpp/editor.cpp",
    "cpp/operations.cpp",
    "cpp/shrink.cpp",
];
/// CGAL's alpha wrap, a baseline: its bridge and C++ are built only with the `baselines` feature.
const WRAP_BRIDGE: &str = "src/wrap/ffi.rs";
const WRAP_CPP: &str = "cpp/wrap.cpp";
/// CGAL's corefinement union, a second union to compare ours with: likewise only with
/// `baselines`.
const COREFINE_BRIDGE: &str = "src/corefine/ffi.rs";
const COREFINE_CPP: &str = "cpp/corefine.cpp";
const HEADERS: &[&str] = &[
    "cpp/bridge.h",
    "cpp/cgal.h",
    "cpp/model.h",
    "cpp/trimesh.h",
    "cpp/helper.h",
    "cpp/guard.h",
    "cpp/editor.h",
    "cpp/corefine.h",
];
/// What every C++ file includes first (CGAL configured alike in all of them; see the file).
const FIRST_INCLUDE: &str = "#include \"obbcage/cpp/cgal.h\"";

/// A header of each Debian package the C++ part needs.
const REQUIRED_HEADERS: &[(&str, &str)] = &[
    ("/usr/include/CGAL/Nef_polyhedron_3.h", "libcgal-dev"),
    // 3D Alpha Wrapping arrived in CGAL 5.5.
    (
        "/usr/include/CGAL/alpha_wrap_3.h",
        "libcgal-dev (5.5 or newer)",
    ),
    (
        "/usr/include/OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh",
        "libopenmesh-dev",
    ),
];

fn main() {
    let missing: Vec<&str> = REQUIRED_HEADERS
        .iter()
        .filter(|(header, _)| !Path::new(header).exists())
        .map(|&(_, package)| package)
        .collect();
    if !missing.is_empty() {
        panic!(
            "\n\nobbcage needs C++ headers that are not installed.\n\
             On Debian or Ubuntu run:\n\n    apt-get install -y libcgal-dev libopenmesh-dev\n\n\
             (missing: {}; CGAL brings GMP, MPFR and Boost with it)\n",
            missing.join(", ")
        );
    }

    let baselines = std::env::var_os("CARGO_FEATURE_BASELINES").is_some();
    let mut bridges = vec![BRIDGE];
    let mut cpp_files = CPP_FILES.to_vec();
    if baselines {
        bridges.extend([WRAP_BRIDGE, COREFINE_BRIDGE]);
        cpp_files.extend([WRAP_CPP, COREFINE_CPP]);
    }

    for file in &cpp_files {
        let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{file}: {e}"));
        let first = text.lines().find(|line| line.starts_with("#include"));
        if !first.is_some_and(|line| line.starts_with(FIRST_INCLUDE)) {
            panic!("{file}: its first #include must be {FIRST_INCLUDE} (see cpp/cgal.h)");
        }
    }

    cxx_build::bridges(&bridges)
        .files(&cpp_files)
        .std("c++17")
        .opt_level(3)
        .debug(false)
        // CGAL's interval arithmetic needs the rounding mode honoured by the compiler.
        .flag("-frounding-math")
        // Rust validates every solid before it crosses the bridge (finite, positive sizes,
        // right-handed frames), so CGAL's own assertions can go: Nef runs about twice as fast.
        .define("NDEBUG", None)
        .define("CGAL_NDEBUG", None)
        .flag_if_supported("-Wno-unused-parameter")
        // OpenMesh's property containers trip a false positive of GCC 12.
        .flag_if_supported("-Wno-maybe-uninitialized")
        .compile("obbcage_cpp");

    for lib in ["gmp", "mpfr", "OpenMeshCore"] {
        println!("cargo:rustc-link-lib={lib}");
    }
    println!("cargo:rerun-if-changed=build.rs");
    for file in [BRIDGE, WRAP_BRIDGE, WRAP_CPP, COREFINE_BRIDGE, COREFINE_CPP]
        .iter()
        .chain(CPP_FILES)
        .chain(HEADERS)
    {
        println!("cargo:rerun-if-changed={file}");
    }
}
