//! A baseline to compare our cages with: CGAL's 3D alpha wrap of the model (Portaneri, Rouxel-Labbé,
//! Hemmer, Cohen-Steiner, Alliez, *Alpha Wrapping with an Offset*, SIGGRAPH 2022), not part of
//! the paper's pipeline.
//!
//! The wrap is a closed, 2-manifold, self-intersection-free surface that strictly contains the
//! input, at about `offset` from it; `alpha` bounds the size of the cavities it can enter, so a
//! larger alpha gives a coarser wrap. Unlike our cages it is not checked against the model by
//! exact predicates on the rounded output, and it has no parts structure: [`crate::stages::verify`]
//! tells how it fares.

mod ffi;

use crate::mesh::{aabb_diagonal, Mesh};
use ffi::bridge;
use thiserror::Error;

/// Smallest alpha accepted, as a fraction of the model's bounding-box diagonal: below it the
/// wrap has millions of triangles and may exhaust memory.
pub const MIN_ALPHA_FRACTION: f64 = 1e-3;

/// Why a wrap could not be made. `BadParam`, `TooFine` and `PointCloud` come from the input.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum WrapError {
    /// A length is not finite and > 0, or a search parameter is out of its range.
    #[error("alpha wrap: {name} must be a finite length > 0, got {value}")]
    BadParam {
        /// The parameter's name.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// Alpha is below [`MIN_ALPHA_FRACTION`] of the model's bounding-box diagonal.
    #[error(
        "alpha wrap: alpha {alpha} is below {min} (1/1000 of the model's box diagonal); \
         the wrap would be huge, pick a larger alpha"
    )]
    TooFine {
        /// The alpha given, in model units.
        alpha: f64,
        /// The smallest alpha accepted for this model, in model units.
        min: f64,
    },
    /// The model has no triangles.
    #[error("alpha wrap: the model has no triangles (point clouds are not wrapped yet)")]
    PointCloud,
    /// CGAL threw; the message is CGAL's.
    #[error("CGAL alpha wrap failed: {0}")]
    Cgal(String),
    /// CGAL returned arrays that are not a valid [`Mesh`]; the message says why.
    #[error("the alpha wrap produced an invalid mesh: {0}")]
    BadOutput(String),
}

impl WrapError {
    /// True when the error comes from the input or the parameters, not from CGAL.
    pub fn is_input_error(&self) -> bool {
        matches!(
            self,
            WrapError::BadParam { .. } | WrapError::TooFine { .. } | WrapError::PointCloud
        )
    }
}

/// The alpha wrap of `model`'s triangles (as a soup: orientation and closedness do not matter).
/// `alpha` and `offset` are absolute lengths in model units, finite and > 0; alpha must be at
/// least [`MIN_ALPHA_FRACTION`] of the model's bounding-box diagonal. The result has outward
/// triangles.
pub fn alpha_wrap(model: &Mesh, alpha: f64, offset: f64) -> Result<Mesh, WrapError> {
    // NDEBUG is defined for the C++, so CGAL would not catch a bad value: check here.
    for (name, value) in [("alpha", alpha), ("offset", offset)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(WrapError::BadParam { name, value });
        }
    }
    if model.is_point_cloud() {
        return Err(WrapError::PointCloud);
    }
    let min = MIN_ALPHA_FRACTION * aabb_diagonal(model);
    if alpha < min {
        return Err(WrapError::TooFine { alpha, min });
    }
    let wrap = bridge::alpha_wrap(
        model.flat_positions(),
        model.flat_triangles(),
        alpha,
        offset,
    )
    .map_err(|e| WrapError::Cgal(e.what().to_string()))?;
    Mesh::from_flat(&wrap.positions, &wrap.triangles)
        .map_err(|e| WrapError::BadOutput(e.to_string()))
}

/// How [`wrap_to_vertex_count`] searches for alpha. Not from the paper: the wrap is a baseline.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchParams {
    /// Accepted relative difference between the wrap's and the target vertex count,
    /// `|count / target - 1|`; finite and > 0. Default 0.1.
    pub tolerance: f64,
    /// Wraps computed at most; at least 1. Default 12.
    pub tries: usize,
    /// Range of alpha searched, `[low, high]` as fractions of the model's bounding-box diagonal,
    /// `0 < low < high` (alpha still has to pass [`MIN_ALPHA_FRACTION`]). Default
    /// `[0.003, 4]`: from a dense wrap to a blob of a dozen vertices (with offset alpha/30,
    /// homer's wrap has 58 vertices at 0.5 and 13 at 4; holes and concavities narrower than
    /// alpha get filled on the way).
    pub alpha_range_of_diagonal: [f64; 2],
    /// `offset = alpha * offset_ratio`; finite and > 0. Default 1/30, the ratio CGAL uses when
    /// no offset is given.
    pub offset_ratio: f64,
}

impl Default for MatchParams {
    fn default() -> Self {
        MatchParams {
            tolerance: 0.1,
            tries: 12,
            alpha_range_of_diagonal: [0.003, 4.0],
            offset_ratio: 1.0 / 30.0,
        }
    }
}

/// The wrap whose vertex count came closest to the target.
#[derive(Debug, Clone)]
pub struct Matched {
    /// The wrap, outward triangles.
    pub mesh: Mesh,
    /// The alpha it was made with, in model units.
    pub alpha: f64,
    /// The offset it was made with, in model units.
    pub offset: f64,
    /// Wraps computed by the search.
    pub tries: usize,
    /// True when the vertex count is within the tolerance of the target.
    pub within_tolerance: bool,
}

/// Searches alpha so that the wrap has about `target` vertices (at least 1): bisection on alpha
/// in log space within `alpha_range_of_diagonal` (a larger alpha gives fewer vertices). While
/// the bracket allows, the next alpha is guessed from the wrap's vertex count scaling as
/// `alpha^-2` (surface area over the area per vertex), which usually lands within the tolerance
/// in two to four wraps. Returns the closest wrap found, within the tolerance or not.
pub fn wrap_to_vertex_count(
    model: &Mesh,
    target: usize,
    params: &MatchParams,
) -> Result<Matched, WrapError> {
    let bad = |name, value| Err(WrapError::BadParam { name, value });
    if !(params.tolerance.is_finite() && params.tolerance > 0.0) {
        return bad("tolerance", params.tolerance);
    }
    let [lo_fraction, hi_fraction] = params.alpha_range_of_diagonal;
    if !(lo_fraction.is_finite() && lo_fraction > 0.0 && hi_fraction > lo_fraction) {
        return bad("alpha_range_of_diagonal", lo_fraction);
    }
    if !(params.offset_ratio.is_finite() && params.offset_ratio > 0.0) {
        return bad("offset_ratio", params.offset_ratio);
    }
    if target == 0 || params.tries == 0 {
        return bad("target or tries", 0.0);
    }
    let diagonal = aabb_diagonal(model);
    let (mut lo, mut hi) = ((lo_fraction * diagonal).ln(), (hi_fraction * diagonal).ln());
    let mut guess = 0.5 * (lo + hi);
    let mut best: Option<(f64, Matched)> = None;
    let mut tries = 0;
    while tries < params.tries {
        tries += 1;
        let alpha = guess.exp();
        let offset = alpha * params.offset_ratio;
        let mesh = alpha_wrap(model, alpha, offset)?;
        let count = mesh.positions().len();
        let error = (count as f64 / target as f64 - 1.0).abs();
        if best.as_ref().map_or(true, |(e, _)| error < *e) {
            best = Some((
                error,
                Matched {
                    mesh,
                    alpha,
                    offset,
                    tries,
                    within_tolerance: error <= params.tolerance,
                },
            ));
        }
        if error <= params.tolerance {
            break;
        }
        if count > target {
            lo = guess;
        } else {
            hi = guess;
        }
        // count ~ alpha^-2: ln(alpha) moves by half the log ratio of the counts.
        let predicted = guess + 0.5 * (count as f64 / target as f64).ln();
        let margin = 0.05 * (hi - lo);
        guess = if predicted > lo + margin && predicted < hi - margin {
            predicted
        } else {
            0.5 * (lo + hi)
        };
    }
    let (_, mut matched) = best.expect("at least one try");
    matched.tries = tries;
    Ok(matched)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stages::verify::{topology, verify};
    use crate::testshapes::{boxes, cuboid};

    #[test]
    fn a_cube_is_wrapped_closed_and_around_it() {
        let model = cuboid([0.0; 3], [1.0; 3]);
        let wrap = alpha_wrap(&model, 0.2, 0.02).unwrap();
        assert!(topology(&wrap).is_closed_manifold());
        let v = verify(&wrap, &model).unwrap();
        assert_eq!(v.inside_fraction, 1.0, "{:?}", v.failures());
        assert_eq!(v.cage_model_pairs, 0, "{:?}", v.failures());
        assert!(v.cage_volume > 1.0);
    }

    #[test]
    fn a_larger_alpha_gives_fewer_vertices() {
        // An L: the fine wrap follows the inner corner, the coarse one bridges it.
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 0.0, 0.0], [1.0, 5.0, 1.0]),
        ]);
        let fine = alpha_wrap(&model, 0.3, 0.01).unwrap();
        let coarse = alpha_wrap(&model, 1.5, 0.05).unwrap();
        assert!(
            coarse.positions().len() < fine.positions().len(),
            "coarse {} vs fine {} vertices",
            coarse.positions().len(),
            fine.positions().len()
        );
        for wrap in [&fine, &coarse] {
            assert!(topology(wrap).is_closed_manifold());
            assert_eq!(verify(wrap, &model).unwrap().inside_fraction, 1.0);
        }
    }

    #[test]
    fn bad_alpha_or_offset_is_an_error_not_a_crash() {
        let model = cuboid([0.0; 3], [1.0; 3]);
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                alpha_wrap(&model, bad, 0.01),
                Err(WrapError::BadParam { name: "alpha", .. })
            ));
            assert!(matches!(
                alpha_wrap(&model, 0.2, bad),
                Err(WrapError::BadParam { name: "offset", .. })
            ));
        }
        let err = alpha_wrap(&model, 1e-6, 1e-7).unwrap_err();
        assert!(matches!(err, WrapError::TooFine { .. }) && err.is_input_error());
        let cloud = Mesh::new(model.positions().to_vec(), Vec::new()).unwrap();
        assert_eq!(
            alpha_wrap(&cloud, 0.2, 0.01).unwrap_err(),
            WrapError::PointCloud
        );
    }

    #[test]
    fn the_search_lands_near_the_target() {
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 0.0, 0.0], [1.0, 5.0, 1.0]),
        ]);
        let m = wrap_to_vertex_count(&model, 200, &MatchParams::default()).unwrap();
        let n = m.mesh.positions().len();
        assert!(m.tries <= MatchParams::default().tries);
        assert!(
            m.within_tolerance == ((n as f64 / 200.0 - 1.0).abs() <= 0.1),
            "{n} vertices"
        );
        assert!((100..400).contains(&n), "{n} vertices for a target of 200");
    }
}
