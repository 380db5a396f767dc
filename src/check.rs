//! Checks any cage against its model: a hand-made cage, an alpha wrap, another tool's output.
//! The same exact verification ([`verify_with`]) and the same figures ([`measure`]) that every
//! cage [`generate_cage`](crate::generate_cage) makes gets, so the two can be compared number for
//! number.

use crate::error::Error;
use crate::mesh::Mesh;
use crate::stages::metrics::{measure, Metrics};
use crate::stages::verify::{verify_with, Verification, VerifyParams};
use crate::stages::voxel::initial_box_or_slab;

/// The verdict on a cage and its figures.
#[derive(Debug, Clone)]
pub struct CheckedCage {
    /// The exact checks; [`Verification::passed`] is the verdict and
    /// [`Verification::diagnosis`] says where a failed cage fails.
    pub verification: Verification,
    /// Table 1's figures and ours, measured as for a generated cage; `obbs` is 0 (the cage was
    /// not made from boxes here).
    pub metrics: Metrics,
    /// Diagonal of the model's initial box (the one the pipeline voxelizes in), in model
    /// units: the scale of the scaled distances.
    pub initial_box_diagonal: f64,
}

/// Verifies `cage` around `model` with the requirements of `params` and measures it. A failed
/// check is a result, not an error: the errors are a model without triangles, a model on one
/// line, a bad clearance, and internal failures. A flat model's cage is judged as any other:
/// the inside test on the model's points, the contact test on its triangles.
pub fn check(cage: &Mesh, model: &Mesh, params: &VerifyParams) -> Result<CheckedCage, Error> {
    let diagonal = initial_box_or_slab(model)?.diagonal();
    let verification = verify_with(cage, model, params)?;
    let metrics = measure(
        cage,
        model,
        0,
        &verification.vertex_distances,
        diagonal,
        params.hausdorff,
        &params.gaps,
    );
    Ok(CheckedCage {
        verification,
        metrics,
        initial_box_diagonal: diagonal,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::cuboid;

    #[test]
    fn a_box_around_a_box_is_measured_as_generate_measures() {
        let model = cuboid([0.0; 3], [1.0; 3]);
        let cage = cuboid([-0.1; 3], [1.1; 3]);
        let c = check(&cage, &model, &VerifyParams::default()).unwrap();
        assert!(c.verification.passed(), "{:?}", c.verification.failures());
        assert!((c.initial_box_diagonal - 3f64.sqrt()).abs() < 1e-12);
        // Each cage corner is 0.1 * sqrt 3 from the model: a tenth of the diagonal.
        assert!((c.metrics.scaled_distance_max - 0.1).abs() < 1e-12);
        assert!((c.metrics.volume_ratio.unwrap() - 1.2f64.powi(3)).abs() < 1e-9);
    }

    #[test]
    fn a_flat_model_is_judged_as_any_other() {
        let flat = Mesh::new(
            vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            vec![[0, 1, 2]],
        )
        .unwrap();
        let around = cuboid([-0.1; 3], [1.1; 3]);
        let c = check(&around, &flat, &VerifyParams::default()).unwrap();
        assert!(c.verification.passed(), "{:?}", c.verification.failures());
        assert!(c.metrics.volume_ratio.is_none());
        let reason = c.metrics.volume_ratio_reason.as_deref().unwrap();
        assert!(reason.contains("flat"), "{reason}");
        let slab = c.metrics.slab.unwrap();
        assert_eq!(slab.model_thickness, 0.0);
        assert!((slab.thickness - 1.2).abs() < 1e-12, "{slab:?}");
        let mut room = [slab.below, slab.above];
        room.sort_by(f64::total_cmp);
        assert!(
            (room[0] - 0.1).abs() < 1e-12 && (room[1] - 1.1).abs() < 1e-12,
            "{slab:?}"
        );
        assert!((slab.clearance - 0.1).abs() < 1e-12, "{slab:?}");
        // A cage through the model's plane meets its triangle: the contact test fails it.
        let through = cuboid([-0.1, -0.1, -0.1], [1.1, 1.1, 0.0]);
        let c = check(&through, &flat, &VerifyParams::default()).unwrap();
        assert!(!c.verification.passed());
        // A model on one line is still an input error.
        let line = Mesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]], vec![]).unwrap();
        let e = check(&around, &line, &VerifyParams::default()).unwrap_err();
        assert!(e.is_input_error(), "{e}");
    }
}
