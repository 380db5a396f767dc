//! Two-sided Hausdorff distance between two triangle surfaces (DESIGN "Metrics"), sampled.
//!
//! Each surface is sampled on a barycentric grid fine enough that every point of it lies within
//! `spacing / sqrt(3)` of a sample: its vertices, plus, on each triangle, the grid with
//! `ceil(longest edge / spacing)` steps per edge. The distance of every sample to the other
//! surface is exact up to rounding (CGAL AABB tree). So each one-sided figure is a lower bound
//! of the true one-sided Hausdorff distance and at most [`Hausdorff::error_bound`] below it.

use crate::ffi::bridge;
use crate::mesh::Mesh;
use thiserror::Error;

/// Samples allowed on one surface before [`hausdorff`] refuses with
/// [`DistanceError::TooManySamples`] (each costs 3 `f64`, plus a distance query).
pub const MAX_SAMPLES: usize = 20_000_000;

/// Why a distance could not be measured.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DistanceError {
    /// The spacing is not a finite length > 0.
    #[error("sample spacing must be a finite length > 0, got {0}")]
    BadSpacing(f64),
    /// One of the meshes is a point cloud.
    #[error("a surface has no triangles")]
    NoTriangles,
    /// The spacing would need more than [`MAX_SAMPLES`] samples on one surface.
    #[error("spacing {spacing} needs {samples} samples (cap {MAX_SAMPLES}); use a larger spacing")]
    TooManySamples {
        /// The spacing asked for, in model units.
        spacing: f64,
        /// The samples it would take.
        samples: usize,
    },
    /// The CGAL query threw; the message is CGAL's.
    #[error("CGAL distance query failed: {0}")]
    Cgal(String),
}

/// One-sided distances between surfaces `a` and `b`, from samples `spacing` apart; all in
/// model units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hausdorff {
    /// Largest distance from a point of `a` to surface `b` (for a cage `a`: how far the cage
    /// strays from the model).
    pub a_to_b: f64,
    /// Largest distance from a point of `b` to surface `a`.
    pub b_to_a: f64,
    /// Sample spacing used: no sub-edge of the sampling grid is longer.
    pub spacing: f64,
}

impl Hausdorff {
    /// The two-sided Hausdorff distance, `max(a_to_b, b_to_a)`.
    pub fn distance(&self) -> f64 {
        self.a_to_b.max(self.b_to_a)
    }

    /// How far below the true value each figure can be: every surface point is within
    /// `spacing / sqrt(3)` of a sample (the farthest point of a triangle from its corners is
    /// at most its longest edge over sqrt(3) away), and distance to a set is 1-Lipschitz.
    pub fn error_bound(&self) -> f64 {
        error_bound(self.spacing)
    }
}

/// How far below the true value a one-sided distance sampled `spacing` apart can be, in the unit
/// of `spacing` (see [`Hausdorff::error_bound`]).
pub(crate) fn error_bound(spacing: f64) -> f64 {
    spacing / 3f64.sqrt()
}

/// Samples on `mesh`'s triangles, 3 coordinates each: the vertices used by a triangle, then
/// per triangle the non-corner points of a barycentric grid with sub-edges at most `spacing`.
pub(crate) fn surface_samples(mesh: &Mesh, spacing: f64) -> Result<Vec<f64>, DistanceError> {
    if !(spacing.is_finite() && spacing > 0.0) {
        return Err(DistanceError::BadSpacing(spacing));
    }
    let p = mesh.positions();
    let steps: Vec<usize> = mesh
        .triangles()
        .iter()
        .map(|t| {
            let longest = (0..3)
                .map(|k| dist(p[t[k] as usize], p[t[(k + 1) % 3] as usize]))
                .fold(0.0, f64::max);
            // Float precision: the ratio may be huge for a tiny spacing; the cap below catches it.
            (longest / spacing).ceil().clamp(1.0, 1e6) as usize
        })
        .collect();
    let mut used = vec![false; p.len()];
    for t in mesh.triangles() {
        for &v in t {
            used[v as usize] = true;
        }
    }
    let grid: usize = steps.iter().map(|&n| (n + 1) * (n + 2) / 2 - 3).sum();
    let samples = grid + used.iter().filter(|&&u| u).count();
    if samples > MAX_SAMPLES {
        return Err(DistanceError::TooManySamples { spacing, samples });
    }
    let mut out = Vec::with_capacity(3 * samples);
    for (v, _) in used.iter().enumerate().filter(|(_, &u)| u) {
        out.extend_from_slice(&p[v]);
    }
    for (t, &n) in mesh.triangles().iter().zip(&steps) {
        let [a, b, c] = t.map(|i| p[i as usize]);
        for i in 0..=n {
            for j in 0..=n - i {
                if (i == 0 && j == 0) || i == n || j == n {
                    continue; // a corner, sampled once above
                }
                let (u, w) = (i as f64 / n as f64, j as f64 / n as f64);
                for k in 0..3 {
                    out.push(a[k] + u * (b[k] - a[k]) + w * (c[k] - a[k]));
                }
            }
        }
    }
    Ok(out)
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

/// Largest distance from the samples of `from` to the triangles of `to`.
fn one_sided(from: &Mesh, to: &Mesh, spacing: f64) -> Result<f64, DistanceError> {
    let samples = surface_samples(from, spacing)?;
    let d = bridge::distances_to_surface(to.flat_positions(), to.flat_triangles(), &samples)
        .map_err(|e| DistanceError::Cgal(e.what().to_string()))?;
    Ok(d.iter().cloned().fold(0.0, f64::max))
}

/// The sampled two-sided Hausdorff distance between the surfaces `a` and `b` (any triangle
/// meshes, open or closed), each sampled with sub-edges at most `spacing` long (model units);
/// see the module doc for the accuracy. Cost: about `2 * area / spacing^2` distance queries
/// per surface.
pub fn hausdorff(a: &Mesh, b: &Mesh, spacing: f64) -> Result<Hausdorff, DistanceError> {
    if a.is_point_cloud() || b.is_point_cloud() {
        return Err(DistanceError::NoTriangles);
    }
    Ok(Hausdorff {
        a_to_b: one_sided(a, b, spacing)?,
        b_to_a: one_sided(b, a, spacing)?,
        spacing,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::cuboid;

    #[test]
    fn concentric_cubes_are_their_corner_gap_and_face_gap_apart() {
        // Outer cube [-0.1, 1.1]^3 around the unit cube: the farthest outer points are its
        // corners, 0.1 * sqrt(3) from the inner corners; every inner point is 0.1 from the
        // nearest outer face.
        let inner = cuboid([0.0; 3], [1.0; 3]);
        let outer = cuboid([-0.1; 3], [1.1; 3]);
        let h = hausdorff(&outer, &inner, 0.05).unwrap();
        let corner = 0.1 * 3f64.sqrt();
        assert!(
            (h.a_to_b - corner).abs() < 1e-12,
            "outer to inner {} vs {corner}",
            h.a_to_b
        );
        assert!(
            h.b_to_a <= 0.1 + 1e-12 && h.b_to_a >= 0.1 - h.error_bound(),
            "inner to outer {} vs 0.1",
            h.b_to_a
        );
        assert_eq!(h.distance(), h.a_to_b);
    }

    #[test]
    fn an_offset_face_is_found_between_the_samples() {
        // A unit cube and the same cube with one corner pulled up by 0.3: the farthest point of
        // the pulled cube is that corner (distance to a convex set is convex, so its maximum
        // on a triangle is at a corner); the unit cube's points are nearer to the pulled one.
        let a = cuboid([0.0; 3], [1.0; 3]);
        let mut p = a.positions().to_vec();
        p[7][2] = 1.3; // corner (1, 1, 1)
        let b = Mesh::new(p, a.triangles().to_vec()).unwrap();
        let h = hausdorff(&b, &a, 0.1).unwrap();
        assert!((h.a_to_b - 0.3).abs() < 1e-12, "{}", h.a_to_b);
        assert!(h.b_to_a > 0.0 && h.b_to_a < 0.3, "{}", h.b_to_a);
    }

    #[test]
    fn samples_cover_each_triangle_to_the_spacing() {
        let cube = cuboid([0.0; 3], [1.0; 3]);
        let s = surface_samples(&cube, 0.25).unwrap();
        // 8 corners, then per triangle (diagonal sqrt 2 -> 6 steps): 28 grid points - 3 corners.
        assert_eq!(s.len() / 3, 8 + 12 * 25);
        assert!(matches!(
            surface_samples(&cube, 0.0),
            Err(DistanceError::BadSpacing(_))
        ));
        assert!(matches!(
            surface_samples(&cube, 1e-9),
            Err(DistanceError::TooManySamples { .. })
        ));
    }
}
