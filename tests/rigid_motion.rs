//! Robustness to rigid motion (paper 3.4, Fig. 11): a rotated and moved model gets nearly the
//! same boxes (count within 15%) and cage (volume ratio within 10%, mean distance within 15%, max distance within 40%,
//! vertex count within 25%), moved with it.
//!
//! Tier: fast (about 2 s in a release build on two cores).

use glam::{DMat3, DVec3};
use obbcage::io::read_mesh;
use obbcage::mesh::Mesh;
use obbcage::{generate_cage, Cage, CageParams};
use std::path::PathBuf;

fn homer() -> Mesh {
    read_mesh(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/homer.off")).unwrap()
}

fn moved(model: &Mesh, rotation: DMat3, shift: DVec3) -> Mesh {
    let positions = model
        .positions()
        .iter()
        .map(|&p| (rotation * DVec3::from_array(p) + shift).to_array())
        .collect();
    Mesh::new(positions, model.triangles().to_vec()).unwrap()
}

fn close(a: f64, b: f64, tolerance: f64) -> bool {
    (a - b).abs() <= tolerance * a.abs().max(b.abs())
}

#[test]
fn the_cage_moves_with_the_model() {
    let model = homer();
    let base: Cage = generate_cage(&model, &CageParams::default()).unwrap();
    let diagonal = base.info.initial_box_diagonal;
    let motions = [
        (
            DMat3::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 1.1),
            DVec3::new(3.0, -2.0, 0.5),
        ),
        (
            DMat3::from_axis_angle(DVec3::new(-0.3, 0.2, 1.0).normalize(), 2.7),
            DVec3::new(-10.0, 4.0, 7.0),
        ),
        (
            DMat3::from_axis_angle(DVec3::Y, std::f64::consts::FRAC_PI_2),
            DVec3::ZERO,
        ),
    ];
    for (k, (rotation, shift)) in motions.into_iter().enumerate() {
        let cage = generate_cage(&moved(&model, rotation, shift), &CageParams::default()).unwrap();
        assert!(
            cage.verification.passed(),
            "motion {k}: {:?}",
            cage.verification.failures()
        );
        // Voxels that a triangle only grazes may classify differently once the coordinates
        // are rotated and rounded, so the tree may differ by a box or two.
        let (n, n0) = (cage.metrics.obbs as f64, base.metrics.obbs as f64);
        assert!(close(n, n0, 0.15), "motion {k}: {n} boxes against {n0}");
        let (r, r0) = (
            cage.metrics.volume_ratio.unwrap(),
            base.metrics.volume_ratio.unwrap(),
        );
        // The shrink flow is greedy: a box or a vertex more in one pose sends it down another
        // path (measured, Homer: 1.810 at rest, 1.704, 1.771 and 1.728 in these poses, with 55,
        // 57, 58 and 58 vertices; before the flow's later rounds and slides 1.856, 1.981, 1.853
        // and 1.870; without the flow 2.192, 2.242, 2.232 and 2.144), so 10% here.
        assert!(
            close(r, r0, 0.10),
            "motion {k}: volume ratio {r} against {r0}"
        );
        let (d, d0) = (
            cage.metrics.scaled_distance_max,
            base.metrics.scaled_distance_max,
        );
        // The max is one vertex's: a far corner that the flow moves in one pose may stay in
        // another (measured, Homer: 0.0852 at rest, 0.0588, 0.0549 and 0.0645 in these poses;
        // without the flow 0.1295, 0.1436, 0.1292, 0.1436), so 40% here; the mean, over every
        // vertex, varies less (0.0228, 0.0210, 0.0221, 0.0217).
        assert!(
            close(d, d0, 0.40),
            "motion {k}: max distance {d} against {d0}"
        );
        let (m, m0) = (
            cage.metrics.scaled_distance_mean,
            base.metrics.scaled_distance_mean,
        );
        assert!(
            close(m, m0, 0.15),
            "motion {k}: mean distance {m} against {m0}"
        );
        // The clean-up works in vertex order, which follows the coordinates, so the vertex
        // counts differ somewhat from pose to pose.
        let v = cage.metrics.cage_vertices as f64;
        assert!(
            close(v, base.metrics.cage_vertices as f64, 0.25),
            "motion {k}: {v} cage vertices"
        );
        // The cage went where the model went. Which short edges the clean-up collapses differs
        // a little between poses (measured: up to 0.0103 diagonals on these three motions).
        let expected =
            rotation * DVec3::from_array(base.mesh.volume_centroid().expect("closed")) + shift;
        let off = DVec3::from_array(cage.mesh.volume_centroid().expect("closed"))
            .distance(expected)
            / diagonal;
        assert!(
            off < 0.02,
            "motion {k}: the cage's centroid is {off} diagonals off"
        );
    }
}
