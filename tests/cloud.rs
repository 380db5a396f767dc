//! Point clouds (paper 3.3, Fig. 10): the paper's octopus cloud of Table 1 (149 671 points,
//! sampled here from the catalogue octopus with a fixed seed) gets a verified cage; a cloud
//! sampled from the horse gets a cage of about the volume of the horse mesh's cage; the CLI
//! takes clouds in every format, and `check` takes a cloud model.
//!
//! Tier: fast (about 12 s in a release build on two cores).

mod common;

use common::{error_lines, repo_model, run, scratch};
use obbcage::io::{read_mesh, write_mesh};
use obbcage::sample::surface_points;
use obbcage::{generate_cage, CageParams, Mesh};
use std::fs;

fn cloud(model: &str, points: usize) -> Mesh {
    let mesh = read_mesh(&repo_model(model)).unwrap();
    Mesh::new(surface_points(&mesh, points, 1), Vec::new()).unwrap()
}

#[test]
fn the_papers_octopus_cloud_gets_a_verified_cage() {
    let octopus = cloud("octopus.off", 149_671);
    assert!(octopus.is_point_cloud());
    let cage = generate_cage(&octopus, &CageParams::default()).unwrap();
    let v = &cage.verification;
    assert!(v.passed(), "{:?}", v.failures());
    // Every point is its own probe: all of them were tested, exactly.
    assert_eq!(v.inside_fraction, 1.0);
    assert_eq!(cage.metrics.model_vertices, 149_671);
    assert!(cage.metrics.volume_ratio.is_none(), "a cloud has no volume");
    // Cage vertex to nearest point, scaled as in Table 1: near, never on, and the farthest no
    // farther than the paper's (0.115; ours measured 0.091 a release before and 0.110 now: the
    // farthest vertex moves with any change of the flow).
    let m = &cage.metrics;
    assert!(
        m.scaled_distance_min > 0.0 && m.scaled_distance_max < 0.115,
        "{m:?}"
    );
}

#[test]
fn a_cloud_of_the_horse_gets_the_volume_of_the_horse_meshs_cage() {
    let mesh = read_mesh(&repo_model("horse.off")).unwrap();
    // Both at the defaults, the shrink flow included (measured: the cloud's cage 0.0659, the
    // mesh's 0.0639, +3%; a release before, 0.0676 and 0.0632, +7%).
    let of_mesh = generate_cage(&mesh, &CageParams::default()).unwrap();
    let points = Mesh::new(surface_points(&mesh, 50_000, 1), Vec::new()).unwrap();
    let of_cloud = generate_cage(&points, &CageParams::default()).unwrap();
    assert!(of_cloud.verification.passed());
    let (a, b) = (of_mesh.mesh.signed_volume(), of_cloud.mesh.signed_volume());
    assert!(
        (b - a).abs() < 0.10 * a,
        "cloud cage volume {b} against the mesh cage's {a}"
    );
}

#[test]
fn the_cli_takes_clouds_in_every_format_and_check_takes_a_cloud_model() {
    let dir = scratch("formats");
    let points = cloud("spot.obj", 20_000);
    // Text points with extra columns and a comment, as scanners write them.
    let mut xyz = String::from("# x y z nx ny nz\n");
    for p in points.positions() {
        xyz.push_str(&format!("{} {} {} 0 0 1\n", p[0], p[1], p[2]));
    }
    fs::write(dir.join("spot.xyz"), xyz).unwrap();
    write_mesh(&dir.join("spot.ply"), &points).unwrap();
    write_mesh(&dir.join("spot.off"), &points).unwrap();
    write_mesh(&dir.join("spot.obj"), &points).unwrap();
    for name in ["spot.xyz", "spot.ply", "spot.off", "spot.obj"] {
        let cage = format!("{name}.cage.obj");
        let out = run(&dir, &["generate", name, "-o", &cage, "-q"]);
        assert!(out.status.success(), "{name}: {:?}", error_lines(&out));
        let out = run(&dir, &["check", name, &cage, "-q"]);
        assert!(out.status.success(), "{name}: {:?}", error_lines(&out));
    }
    // A cage cannot be written as points.
    let out = run(&dir, &["generate", "spot.xyz", "-o", "cage.xyz"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        error_lines(&out)[0].contains("cage.xyz"),
        "{:?}",
        error_lines(&out)
    );
}
