//! Open models (paper 2.1, 3.7): a closed catalogue model with holes cut into it gets nearly the
//! cage of the closed one, once its boundary loops are filled for the voxelization.
//!
//! Tier: fast (about 10 s in a release build on two cores).

use obbcage::io::read_mesh;
use obbcage::mesh::Mesh;
use obbcage::{generate_cage, Cage, CageParams};
use obbcage_support::holes::{all_horse_holes, cut};

fn model(name: &str) -> Mesh {
    read_mesh(&obbcage_support::models().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn verified(mesh: &Mesh, params: &CageParams, what: &str) -> Cage {
    let cage = generate_cage(mesh, params).unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(
        cage.verification.passed(),
        "{what}: {:?}",
        cage.verification.failures()
    );
    cage
}

#[test]
fn a_horse_cut_open_gets_nearly_the_closed_horses_cage() {
    let closed = model("horse.off");
    let open = cut(&closed, &all_horse_holes());
    let gone = 1.0 - open.triangles().len() as f64 / closed.triangles().len() as f64;
    assert!((0.24..0.26).contains(&gone), "{gone} of the triangles cut");
    let params = CageParams::default();
    let whole = verified(&closed, &params, "closed horse");
    let filled = verified(&open, &params, "cut horse");
    let mut as_given = params.clone();
    as_given.voxel.fill_holes = false;
    let leaky = verified(&open, &as_given, "cut horse, not filled");
    let h = &filled.info.holes;
    assert_eq!(
        whole.info.holes,
        Default::default(),
        "the closed horse has no hole"
    );
    assert_eq!((h.boundary_loops, h.filled), (11, true), "{h:?}");
    // A least-area fill gives n - 2 triangles for a closed walk of n vertices.
    assert_eq!(h.filled_triangles, h.boundary_edges - 2 * h.boundary_loops);
    assert!(!leaky.info.holes.filled && leaky.info.holes.boundary_loops == 11);
    // The volume of each cage against the closed horse's: measured +2.3% filled, -35.9% not.
    // The target is 4%. The figure scatters with the tree and the shrink flow, not
    // only with the fill: the same comparison at resolutions 40 to 56 ranges over -17% to +2%
    // (docs/inputs.md, "Open models", `cargo run --release --example cut -- --measure`), so a
    // change to either can move it.
    let v = whole.mesh.signed_volume();
    let off = |c: &Cage| c.mesh.signed_volume() / v - 1.0;
    let (f, l) = (off(&filled), off(&leaky));
    assert!(
        f.abs() < 0.04,
        "filled: {:+.2}% of the closed horse's cage",
        100.0 * f
    );
    assert!(
        l < -0.25,
        "not filled: {:+.2}%: the inside no longer leaks?",
        100.0 * l
    );
    assert!(filled.info.inner_voxels > 10 * leaky.info.inner_voxels.max(1));
}

#[test]
fn a_closed_model_is_not_touched() {
    // No loop (the dino is closed, with two non-manifold edges): the fill on or off gives the
    // same cage, to the bit.
    let closed = model("dino.off");
    let mut off = CageParams::default();
    off.voxel.fill_holes = false;
    let (a, b) = (
        verified(&closed, &CageParams::default(), "dino"),
        verified(&closed, &off, "dino, fill off"),
    );
    assert_eq!(a.mesh, b.mesh);
    assert_eq!(a.info.holes.boundary_loops, 0);
}

#[test]
fn the_open_shark_gets_an_inside() {
    // The shark's holes leak the flood fill: as given it has no inner voxel at all. Filled, it
    // has (227, measured); its cage has fewer boxes (13 against 20), and `fill_holes: false`
    // still gives the voxels of before. Issue 11 asks for a cage at least as tight as on the
    // issue's day, when the holes leaked and there was no shrink flow: that method is the fill
    // and the flow off (measured 2.21e13 against 1.70e13 now).
    let shark = model("shark_b.off");
    let filled = verified(&shark, &CageParams::default(), "shark");
    let mut off = CageParams::default();
    off.voxel.fill_holes = false;
    let leaky = verified(&shark, &off, "shark, fill off");
    let h = &filled.info.holes;
    assert!(h.filled && h.boundary_loops > 10, "{h:?}");
    assert_eq!(leaky.info.inner_voxels, 0);
    assert!(
        filled.info.inner_voxels > 200,
        "{}",
        filled.info.inner_voxels
    );
    let mut then = off.clone();
    then.improve.tightening = then.improve.tightening.clone().without_shrink();
    let then = verified(&shark, &then, "shark, as on the issue's day");
    let (now, before) = (filled.mesh.signed_volume(), then.mesh.signed_volume());
    assert!(
        now <= before,
        "the filled shark's cage {now:e} against {before:e}"
    );
}

mod common;

#[test]
fn the_cli_says_what_it_did_with_the_holes() {
    let dir = common::scratch("holes");
    let open = cut(&model("horse.off"), &all_horse_holes());
    obbcage::io::write_mesh(&dir.join("cut.off"), &open).unwrap();
    for (flags, says, filled) in [
        (&[][..], "11 boundary loop(s) filled", true),
        (
            &["--no-fill-holes"][..],
            "11 boundary loop(s) left open",
            false,
        ),
    ] {
        let mut args = vec![
            "generate", "cut.off", "-o", "cage.obj", "--report", "r.json",
        ];
        args.extend(flags);
        let out = common::run(&dir, &args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{flags:?}: {stderr}");
        let line = stderr.lines().find(|l| l.starts_with("voxelize")).unwrap();
        assert!(line.contains(says), "{flags:?}: {line}");
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("r.json")).unwrap()).unwrap();
        let holes = &report["info"]["holes"];
        assert_eq!(holes["boundary_loops"], 11, "{holes}");
        assert_eq!(holes["filled"], filled, "{holes}");
        assert_eq!(report["params"]["voxel"]["fill_holes"], filled);
    }
}
