//! Oriented bounding boxes and the principal component analysis that orients them (paper 2.1, 3.1).

use glam::{DMat3, DVec3};
use serde::Serialize;

/// An oriented box: right-handed orthonormal `axes` and, along each, the interval `[lo, hi]` of
/// the coordinate `p . axes[k]` (the frame passes through the world origin).
///
/// Boxes are stored as intervals, not as a centre and half extents, so that two boxes with the
/// same axes and the same interval along one of them have exactly coplanar faces once CGAL builds
/// their corners exactly: near-coplanar faces would give sliver facets that break after rounding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obb {
    /// Unit edge directions, right-handed orthonormal.
    pub axes: [DVec3; 3],
    /// Lower end of the box along each axis, `p . axes[k]`, in model units.
    pub lo: [f64; 3],
    /// Upper end of the box along each axis, `p . axes[k]`, in model units (`hi >= lo`).
    pub hi: [f64; 3],
}

impl Serialize for Obb {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("Obb", 5)?;
        st.serialize_field("center", &self.center().to_array())?;
        st.serialize_field("axes", &self.axes.map(|a| a.to_array()))?;
        st.serialize_field("half_extents", &self.half_extents())?;
        st.serialize_field("lo", &self.lo)?;
        st.serialize_field("hi", &self.hi)?;
        st.end()
    }
}

impl Obb {
    /// Box centre in world coordinates (model units).
    pub fn center(&self) -> DVec3 {
        (0..3).fold(DVec3::ZERO, |c, k| {
            c + self.axes[k] * (0.5 * (self.lo[k] + self.hi[k]))
        })
    }

    /// Half of the edge length along each axis, in model units.
    pub fn half_extents(&self) -> [f64; 3] {
        std::array::from_fn(|k| 0.5 * (self.hi[k] - self.lo[k]))
    }

    /// Box volume, in cubic model units.
    pub fn volume(&self) -> f64 {
        (0..3).map(|k| self.hi[k] - self.lo[k]).product()
    }

    /// Length of the box diagonal, in model units.
    pub fn diagonal(&self) -> f64 {
        2.0 * DVec3::from_array(self.half_extents()).length()
    }

    /// The 8 corners in world coordinates; corner `i` takes `hi` along axis `k` where bit `k`
    /// of `i` is set.
    pub fn corners(&self) -> [DVec3; 8] {
        std::array::from_fn(|i| {
            (0..3).fold(DVec3::ZERO, |p, k| {
                p + self.axes[k]
                    * if i >> k & 1 == 1 {
                        self.hi[k]
                    } else {
                        self.lo[k]
                    }
            })
        })
    }

    /// Coordinate of `p` along axis `k`, relative to the box centre, in model units.
    pub fn local(&self, p: DVec3, k: usize) -> f64 {
        p.dot(self.axes[k]) - 0.5 * (self.lo[k] + self.hi[k])
    }

    /// The same box grown by `factor` (dimensionless, > 0) about its centre, along every axis.
    pub fn scaled(&self, factor: f64) -> Obb {
        let mid = |k: usize| 0.5 * (self.lo[k] + self.hi[k]);
        let half = |k: usize| 0.5 * (self.hi[k] - self.lo[k]) * factor;
        Obb {
            axes: self.axes,
            lo: std::array::from_fn(|k| mid(k) - half(k)),
            hi: std::array::from_fn(|k| mid(k) + half(k)),
        }
    }

    /// The same box with axes reordered longest first. Axes are only permuted and negated
    /// (both exact), never recomputed, so boxes sharing a frame still share it bit for bit; an
    /// odd permutation negates the last axis to stay right-handed.
    pub(crate) fn sorted_longest_first(&self) -> Obb {
        let len = |k: usize| self.hi[k] - self.lo[k];
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| len(b).total_cmp(&len(a)));
        let odd = matches!(order, [0, 2, 1] | [2, 1, 0] | [1, 0, 2]);
        let mut b = Obb {
            axes: order.map(|k| self.axes[k]),
            lo: order.map(|k| self.lo[k]),
            hi: order.map(|k| self.hi[k]),
        };
        if odd {
            b.axes[2] = -b.axes[2];
            (b.lo[2], b.hi[2]) = (-b.hi[2], -b.lo[2]);
        }
        b
    }
}

/// Accumulates an interval along each of three fixed axes, then turns it into an [`Obb`].
#[derive(Debug, Clone)]
pub(crate) struct AxisBounds {
    axes: [DVec3; 3],
    lo: [f64; 3],
    hi: [f64; 3],
}

impl AxisBounds {
    /// Empty bounds along the given right-handed orthonormal axes.
    pub(crate) fn new(axes: [DVec3; 3]) -> AxisBounds {
        AxisBounds {
            axes,
            lo: [f64::INFINITY; 3],
            hi: [f64::NEG_INFINITY; 3],
        }
    }

    /// Grows the bounds to hold the point `p`.
    pub(crate) fn add_point(&mut self, p: DVec3) {
        self.add_cube(p, DVec3::ZERO);
    }

    /// Grows the bounds to hold a cube of the voxel grid centred at `c`, given the half extent
    /// of its projection on each of the bounds' axes (`half_projection[k]`, in model units;
    /// for a cube of half side `h` in the grid frame `g`, `h * sum |axes[k] . g_j|`).
    pub(crate) fn add_cube(&mut self, c: DVec3, half_projection: DVec3) {
        for k in 0..3 {
            let t = c.dot(self.axes[k]);
            let r = half_projection[k];
            self.lo[k] = self.lo[k].min(t - r);
            self.hi[k] = self.hi[k].max(t + r);
        }
    }

    /// The box, or `None` if nothing was added.
    pub(crate) fn to_obb(&self) -> Option<Obb> {
        if (0..3).any(|k| self.lo[k] > self.hi[k]) {
            return None;
        }
        Some(Obb {
            axes: self.axes,
            lo: self.lo,
            hi: self.hi,
        })
    }
}

/// Principal axes of a point set: eigenvectors of the covariance, largest variance first,
/// right-handed, with the eigenvalues.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Principal {
    /// Unit eigenvectors, largest variance first, right-handed.
    pub(crate) axes: [DVec3; 3],
    /// The matching eigenvalues (variances along `axes`, in squared model units), clamped at 0.
    pub(crate) variances: [f64; 3],
}

/// PCA of `points` (paper 2.1). Returns `None` for fewer than 2 points.
pub(crate) fn principal_axes(points: impl Iterator<Item = DVec3> + Clone) -> Option<Principal> {
    let (n, sum) = points
        .clone()
        .fold((0usize, DVec3::ZERO), |(n, s), p| (n + 1, s + p));
    if n < 2 {
        return None;
    }
    let mean = sum / n as f64;
    let mut c = [[0.0f64; 3]; 3];
    for p in points {
        let d = p - mean;
        for i in 0..3 {
            for j in 0..3 {
                c[i][j] += d[i] * d[j];
            }
        }
    }
    let (values, vectors) = symmetric_eigen(c.map(|row| row.map(|x| x / n as f64)));
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| values[b].total_cmp(&values[a]));
    let e0 = vectors[order[0]].normalize();
    let e1 = (vectors[order[1]] - e0 * vectors[order[1]].dot(e0)).normalize();
    Some(Principal {
        axes: [e0, e1, e0.cross(e1)],
        variances: order.map(|k| values[k].max(0.0)),
    })
}

/// Rows `p` and `q` of `m` rotated by the angle of cosine `c` and sine `s`.
fn rotate_rows(m: &mut [[f64; 3]; 3], p: usize, q: usize, c: f64, s: f64) {
    let (rp, rq) = (m[p], m[q]);
    m[p] = std::array::from_fn(|k| c * rp[k] - s * rq[k]);
    m[q] = std::array::from_fn(|k| s * rp[k] + c * rq[k]);
}

/// Eigen-decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations (converges to full
/// double precision in a handful of sweeps; no external linear-algebra crate needed).
fn symmetric_eigen(m: [[f64; 3]; 3]) -> ([f64; 3], [DVec3; 3]) {
    let mut a = m;
    let mut v = DMat3::IDENTITY.to_cols_array_2d();
    for _sweep in 0..50 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        let scale = a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2);
        if off <= 1e-30 * scale.max(f64::MIN_POSITIVE) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in &mut a {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            rotate_rows(&mut a, p, q, c, s);
            // v holds eigenvectors as columns: v[col][row].
            rotate_rows(&mut v, p, q, c, s);
        }
    }
    ([a[0][0], a[1][1], a[2][2]], v.map(DVec3::from_array))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pca_of_a_long_box_finds_its_long_axis() {
        let dir = DVec3::new(1.0, 2.0, 0.5).normalize();
        let side = dir.any_orthonormal_vector();
        let pts: Vec<DVec3> = (0..200)
            .map(|i| dir * (i as f64 * 0.1) + side * ((i % 7) as f64 * 0.01))
            .collect();
        let p = principal_axes(pts.iter().copied()).unwrap();
        assert!(p.axes[0].dot(dir).abs() > 0.999, "axis 0 = {:?}", p.axes[0]);
        assert!(p.variances[0] > p.variances[1] && p.variances[1] >= p.variances[2]);
        let det = p.axes[0].cross(p.axes[1]).dot(p.axes[2]);
        assert!((det - 1.0).abs() < 1e-12, "not right-handed: det {det}");
    }

    #[test]
    fn corners_follow_the_bit_pattern() {
        let b = Obb {
            axes: [DVec3::X, DVec3::Y, DVec3::Z],
            lo: [-1.0, -2.0, -3.0],
            hi: [1.0, 2.0, 3.0],
        };
        let c = b.corners();
        assert_eq!(c[0], DVec3::new(-1.0, -2.0, -3.0));
        assert_eq!(c[5], DVec3::new(1.0, -2.0, 3.0));
        assert_eq!(c[7], DVec3::new(1.0, 2.0, 3.0));
        assert_eq!(b.volume(), 48.0);
    }

    #[test]
    fn sorting_axes_keeps_the_box_and_a_right_handed_frame() {
        let b = Obb {
            axes: [DVec3::X, DVec3::Y, DVec3::Z],
            lo: [0.0, -2.0, 0.0],
            hi: [2.0, 4.0, 4.0],
        };
        let s = b.sorted_longest_first();
        assert_eq!(s.half_extents(), [3.0, 2.0, 1.0]);
        assert_eq!(s.axes[0], DVec3::Y);
        assert_eq!(s.axes[0].cross(s.axes[1]).dot(s.axes[2]), 1.0);
        let mut a: Vec<[i64; 3]> = b
            .corners()
            .iter()
            .map(|p| (*p * 1e6).round().as_i64vec3().to_array())
            .collect();
        let mut c: Vec<[i64; 3]> = s
            .corners()
            .iter()
            .map(|p| (*p * 1e6).round().as_i64vec3().to_array())
            .collect();
        a.sort();
        c.sort();
        assert_eq!(a, c);
    }
}
