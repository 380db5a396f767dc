//! Unit tests of binding, posing and the weights file on tiny shapes.

use super::*;
use crate::testshapes::cuboid;

/// A few points inside the box [-1, 2] x [-1, 1.5] x [-0.5, 1], with two triangles.
fn points() -> Mesh {
    Mesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [1.5, 1.0, 0.5],
            [-0.9, -0.9, -0.4],
            [0.3, 1.4, 0.9],
            [1.9, 0.2, -0.45],
        ],
        vec![[0, 1, 2], [2, 3, 4]],
    )
    .unwrap()
}

fn cage() -> Mesh {
    cuboid([-1.0, -1.0, -0.5], [2.0, 1.5, 1.0])
}

/// `mesh` with every position mapped by `f`.
fn mapped(mesh: &Mesh, f: impl Fn(DVec3) -> DVec3) -> Mesh {
    mesh.map_positions(|p| f(p.into()).to_array()).unwrap()
}

fn assert_close(got: &Mesh, want: &Mesh, tolerance: f64) {
    for (i, (g, w)) in got.positions().iter().zip(want.positions()).enumerate() {
        let error = (DVec3::from(*g) - DVec3::from(*w)).length();
        assert!(error < tolerance, "vertex {i}: {g:?} vs {w:?} ({error:e})");
    }
    assert_eq!(got.triangles(), want.triangles());
}

/// A rotation about an oblique axis, scale 1.7, and a translation.
fn similarity(p: DVec3) -> DVec3 {
    let rotation = glam::DQuat::from_axis_angle(DVec3::new(1.0, 2.0, -0.5).normalize(), 0.8);
    rotation * p * 1.7 + DVec3::new(3.0, -2.0, 0.5)
}

#[test]
fn both_kinds_give_back_the_model_at_rest_and_follow_a_similarity() {
    let (model, cage) = (points(), cage());
    for w in [
        Weights::green(&model, &cage).unwrap(),
        Weights::mean_value(&model, &cage).unwrap(),
    ] {
        assert_close(&w.apply(&cage).unwrap(), &model, 1e-12);
        let posed = w.apply(&mapped(&cage, similarity)).unwrap();
        assert_close(&posed, &mapped(&model, similarity), 1e-12);
    }
}

#[test]
fn mean_value_coordinates_follow_an_affine_map() {
    let (model, cage) = (points(), cage());
    let affine = |p: DVec3| {
        glam::DMat3::from_cols_array(&[1.2, 0.3, -0.1, 0.5, 0.8, 0.2, 0.0, -0.4, 2.0]) * p
            + DVec3::new(0.1, 0.2, 0.3)
    };
    let w = Weights::mean_value(&model, &cage).unwrap();
    assert_close(
        &w.apply(&mapped(&cage, affine)).unwrap(),
        &mapped(&model, affine),
        1e-12,
    );
}

#[test]
fn green_refuses_points_on_or_outside_the_cage() {
    let cage = cage();
    let model = Mesh::new(
        vec![[0.0; 3], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.5, 0.5, 0.5]],
        vec![],
    )
    .unwrap();
    match Weights::green(&model, &cage) {
        Err(DeformError::NotInside {
            count,
            total,
            index,
            distance,
            ..
        }) => {
            assert_eq!((count, total, index), (2, 4, 2));
            assert!((distance - 1.0).abs() < 1e-12, "{distance}");
        }
        other => panic!("{other:?}"),
    }
    // Mean value coordinates take them, and count the one outside.
    let w = Weights::mean_value(&model, &cage).unwrap();
    assert_eq!(w.outside(), 1);
    assert_close(&w.apply(&cage).unwrap(), &model, 1e-12);
}

#[test]
fn a_pose_with_other_triangles_or_vertices_is_refused() {
    let (model, cage) = (points(), cage());
    let w = Weights::green(&model, &cage).unwrap();
    let mut triangles = cage.triangles().to_vec();
    triangles.swap(3, 5);
    let reordered = Mesh::new(cage.positions().to_vec(), triangles).unwrap();
    let message = w.apply(&reordered).unwrap_err().to_string();
    assert!(
        message.contains("triangle 3") && message.contains("vertex order"),
        "{message}"
    );
    let mut positions = cage.positions().to_vec();
    positions.push([0.0; 3]);
    let more = Mesh::new(positions, cage.triangles().to_vec()).unwrap();
    let message = w.apply(&more).unwrap_err().to_string();
    assert!(message.contains("9 vertices, the rest cage 8"), "{message}");
}

#[test]
fn bad_cages_are_refused() {
    let model = points();
    let cage = cage();
    let open = Mesh::new(cage.positions().to_vec(), cage.triangles()[1..].to_vec()).unwrap();
    assert!(matches!(
        Weights::green(&model, &open),
        Err(DeformError::OpenCage)
    ));
    let flipped: Vec<[u32; 3]> = cage
        .triangles()
        .iter()
        .map(|t| [t[0], t[2], t[1]])
        .collect();
    let inward = Mesh::new(cage.positions().to_vec(), flipped).unwrap();
    assert!(matches!(
        Weights::mean_value(&model, &inward),
        Err(DeformError::InwardCage { .. })
    ));
}

#[test]
fn the_file_round_trips_and_checks_what_it_is_used_with() {
    let (model, cage) = (points(), cage());
    for params in [
        DeformParams::paper(),
        DeformParams {
            coordinates: Coordinates::MeanValue,
            precision: Precision::F32,
        },
    ] {
        let w = Weights::bind(&model, &cage, &params).unwrap();
        let bytes = w.encode();
        assert_eq!(Weights::decode(&bytes).unwrap(), w);
        assert!(matches!(
            Weights::decode(&bytes[..bytes.len() - 1]),
            Err(DeformError::Corrupt(_))
        ));
        // A last weight made NaN (the fuzz harness's bit flips, issue 36): refused as a damaged
        // file (exit 2), not found later as a non-finite pose (exit 1, "please report it").
        let mut nan = bytes.clone();
        let last = match params.precision {
            Precision::F32 => f32::NAN.to_le_bytes().to_vec(),
            Precision::F64 => f64::NAN.to_le_bytes().to_vec(),
        };
        let at = nan.len() - last.len();
        nan[at..].copy_from_slice(&last);
        let e = Weights::decode(&nan).unwrap_err();
        assert!(
            matches!(e, DeformError::Corrupt(_)) && e.is_input_error(),
            "{e}"
        );
        w.check_model(&model).unwrap();
        w.check_cage(&cage).unwrap();
        let moved = mapped(&model, |p| p * 0.5);
        assert!(matches!(
            w.check_model(&moved),
            Err(DeformError::ModelMismatch { .. })
        ));
        assert!(matches!(
            w.check_cage(&moved),
            Err(DeformError::CageMismatch { .. })
        ));
    }
    assert!(matches!(
        Weights::decode(b"hello"),
        Err(DeformError::NotWeights)
    ));
    let mut bytes = Weights::green(&model, &cage).unwrap().encode();
    bytes[8] = 9;
    assert!(matches!(
        Weights::decode(&bytes),
        Err(DeformError::Version { found: 9 })
    ));
}

#[test]
fn f32_weights_cost_little() {
    let (model, cage) = (points(), cage());
    let params = DeformParams {
        precision: Precision::F32,
        ..DeformParams::paper()
    };
    let w = Weights::bind(&model, &cage, &params).unwrap();
    assert_eq!(w.bytes_per_vertex(), (8 + 12) * 4);
    assert_close(
        &w.apply(&mapped(&cage, similarity)).unwrap(),
        &mapped(&model, similarity),
        1e-5,
    );
}

#[test]
fn points_near_a_cage_edge_or_vertex_give_finite_continuous_poses() {
    let cage = cage();
    // Each cage vertex moved its own way: no affine map.
    let bent = mapped(&cage, |p| {
        p + DVec3::new((p.y * 3.0).sin(), p.z * p.x, (p.x * 2.0).cos()) * 0.1
    });
    // Toward the edge x = 2, y = 1.5 and toward the vertex (2, 1.5, 1).
    for target in [DVec3::new(2.0, 1.5, 0.25), DVec3::new(2.0, 1.5, 1.0)] {
        let points: Vec<[f64; 3]> = [1e-5, 1e-6, 1e-7, 1e-8]
            .iter()
            .map(|&d| (target - DVec3::new(1.0, 1.0, 1.0).normalize() * d).to_array())
            .collect();
        let near = Mesh::new(points, vec![]).unwrap();
        for w in [
            Weights::green(&near, &cage).unwrap(),
            Weights::mean_value(&near, &cage).unwrap(),
        ] {
            // Green coordinates lose digits next to an edge (about 5e-17 / distance here: the
            // faces' solid angles cancel there), mean value coordinates do not.
            assert_close(&w.apply(&cage).unwrap(), &near, 1e-8);
            let posed = w.apply(&bent).unwrap();
            let p = posed.positions();
            for k in 1..p.len() {
                let step = (DVec3::from(p[k]) - DVec3::from(p[k - 1])).length();
                assert!(
                    step < 1e-4,
                    "{:?} near {target}: step {k} moves {step:e}",
                    w.coordinates()
                );
            }
        }
    }
}

#[test]
fn a_row_reads_the_stored_weights_that_apply_combines() {
    let (model, cage) = (points(), cage());
    for precision in [Precision::F64, Precision::F32] {
        let params = DeformParams {
            coordinates: Coordinates::MeanValue,
            precision,
        };
        let w = Weights::bind(&model, &cage, &params).unwrap();
        assert!(w.row(model.positions().len()).is_none());
        let posed = mapped(&cage, similarity);
        let applied = w.apply(&posed).unwrap();
        for (i, want) in applied.positions().iter().enumerate() {
            let row = w.row(i).unwrap().to_f64();
            assert_eq!(row.len(), cage.positions().len());
            let mut got = DVec3::ZERO;
            for (weight, p) in row.iter().zip(posed.positions()) {
                got += *weight * DVec3::from(*p);
            }
            let error = (got - DVec3::from(*want)).length();
            assert!(error < 1e-6, "vertex {i}: {error:e}");
        }
    }
}
