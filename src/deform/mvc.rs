//! Mean value coordinates for closed triangle meshes (Ju, Schaefer, Warren 2005), in the
//! robust form of their pseudo-code (Fig. 4): a point at a vertex takes that vertex, a point on
//! a triangle takes its barycentric coordinates there, and a triangle whose plane holds the
//! point (outside it) adds nothing. One change: the sines of the spherical angles come from
//! the determinant of the corners' directions (law of sines), which keeps the digits that the
//! pseudo-code's sqrt(1 - c^2) loses near a triangle.
//!
//! Defined everywhere, inside the cage and outside it; a pose is eta' = sum w_i v'_i.

use super::Location;
use crate::deform::green::solid_angle;
use crate::mesh::Mesh;
use glam::DVec3;
use std::collections::HashMap;
use std::f64::consts::PI;

/// Below this distance to a vertex, relative to the cage's size, the point is that vertex.
const VERTEX_EPSILON: f64 = 1e-12;
/// Below this |det| of the unit vectors to a triangle's corners, the point lies in the
/// triangle's plane. The triangle's share of the weights is proportional to det, and below
/// about this value smaller than the rounding error of the formula for it (whose terms cancel
/// as the spherical triangle flattens): on the catalogue's armadillo in its cage, 1e-9 gives the
/// smallest largest error of an affine pose (1.9e-10 of the diagonal; 8.5e-10 with 1e-11, 7.2e-10
/// with 1e-7).
const PLANE_EPSILON: f64 = 1e-9;
/// Below this value of pi - h (h half the spherical triangle's perimeter), a point in the
/// triangle's plane lies on the triangle (inside it, pi - h is 0 to rounding).
const FACE_EPSILON: f64 = 1e-9;

/// The rest cage, prepared for the coordinates of many points.
pub(crate) struct MvcCage {
    vertices: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
    /// The undirected edges, each once.
    edges: Vec<[u32; 2]>,
    /// Per triangle, the edge opposite each corner.
    opposite: Vec<[u32; 3]>,
    /// The cage's bounding-box diagonal, the unit of [`VERTEX_EPSILON`].
    size: f64,
}

/// Per-point working arrays, reused across points.
pub(crate) struct Scratch {
    /// Unit vectors from the point to each vertex.
    u: Vec<DVec3>,
    /// Distances from the point to each vertex.
    r: Vec<f64>,
    /// Per edge: the arc theta between its ends' directions, its sine and its cosine.
    arc: Vec<[f64; 3]>,
}

impl MvcCage {
    /// Prepares `cage` (closed, checked by the caller).
    pub(crate) fn new(cage: &Mesh, size: f64) -> MvcCage {
        let mut edges = Vec::new();
        let mut index: HashMap<(u32, u32), u32> = HashMap::new();
        let opposite = cage
            .triangles()
            .iter()
            .map(|t| {
                std::array::from_fn(|l| {
                    let (a, b) = (t[(l + 1) % 3], t[(l + 2) % 3]);
                    *index.entry((a.min(b), a.max(b))).or_insert_with(|| {
                        edges.push([a, b]);
                        edges.len() as u32 - 1
                    })
                })
            })
            .collect();
        MvcCage {
            vertices: cage.positions().iter().map(|&p| DVec3::from(p)).collect(),
            triangles: cage.triangles().to_vec(),
            edges,
            opposite,
            size,
        }
    }

    /// Working arrays for [`MvcCage::coordinates`].
    pub(crate) fn scratch(&self) -> Scratch {
        Scratch {
            u: vec![DVec3::ZERO; self.vertices.len()],
            r: vec![0.0; self.vertices.len()],
            arc: vec![[0.0; 3]; self.edges.len()],
        }
    }

    /// Writes the weight of each cage vertex for `x` into `row` (summing to 1), and tells where
    /// `x` lies (its distance to the cage as the distance to the nearest vertex or triangle
    /// plane met; exact enough for the warning it feeds).
    pub(crate) fn coordinates(&self, x: DVec3, row: &mut [f64], s: &mut Scratch) -> Location {
        row.fill(0.0);
        for (i, v) in self.vertices.iter().enumerate() {
            let d = *v - x;
            s.r[i] = d.length();
            if s.r[i] < VERTEX_EPSILON * self.size {
                row[i] = 1.0;
                return Location {
                    winding: f64::NAN,
                    distance: 0.0,
                };
            }
            s.u[i] = d / s.r[i];
        }
        // The arc of each edge, from the half-chord sin(theta / 2) = |u_a - u_b| / 2 and
        // cos(theta / 2) = |u_a + u_b| / 2, accurate near 0 and pi alike (the pseudo-code's
        // 2 asin(chord / 2) is not near pi); computed once for the two triangles along it.
        for (arc, &[a, b]) in s.arc.iter_mut().zip(&self.edges) {
            let (ua, ub) = (s.u[a as usize], s.u[b as usize]);
            let (chord, sum) = ((ua - ub).length(), (ua + ub).length());
            *arc = [
                2.0 * chord.atan2(sum),
                0.5 * chord * sum,
                0.25 * (sum * sum - chord * chord),
            ];
        }
        let mut solid_angle_sum = 0.0;
        for (t, opposite) in self.triangles.iter().zip(&self.opposite) {
            let c = t.map(|i| i as usize);
            let u = c.map(|i| s.u[i]);
            solid_angle_sum += solid_angle(u, [1.0; 3]);
            // theta_l: the arc opposite corner l on the unit sphere.
            let arcs = opposite.map(|e| s.arc[e as usize]);
            let theta = arcs.map(|a| a[0]);
            let sin_theta = arcs.map(|a| a[1]);
            let cos_theta = arcs.map(|a| a[2]);
            let h = 0.5 * (theta[0] + theta[1] + theta[2]);
            let det = u[0].dot(u[1].cross(u[2]));
            if det.abs() <= PLANE_EPSILON {
                if PI - h > FACE_EPSILON {
                    // In the triangle's plane, outside it: it adds nothing.
                    continue;
                }
                // On the triangle: its barycentric coordinates.
                row.fill(0.0);
                let mut total = 0.0;
                for l in 0..3 {
                    let w = sin_theta[l] * s.r[c[(l + 2) % 3]] * s.r[c[(l + 1) % 3]];
                    row[c[l]] += w;
                    total += w;
                }
                row.iter_mut().for_each(|w| *w /= total);
                return Location {
                    winding: f64::NAN,
                    distance: 0.0,
                };
            }
            let (sin_h, cos_h) = h.sin_cos();
            let mut cosine = [0.0; 3];
            let mut sine = [0.0; 3];
            for l in 0..3 {
                let (next, prev) = ((l + 1) % 3, (l + 2) % 3);
                // c_l, the cosine of the spherical triangle's angle at corner l, from 1 + c_l
                // (the pseudo-code's formula); its sine s_l from the spherical law of sines,
                // det / (sin theta_next sin theta_prev), rather than the pseudo-code's
                // sqrt(1 - c_l^2), which loses half the digits near a triangle (there c_l
                // tends to -1). The sign is det's, as in the pseudo-code.
                let sin_h_minus = sin_h * cos_theta[l] - cos_h * sin_theta[l];
                cosine[l] = 2.0 * sin_h * sin_h_minus / (sin_theta[next] * sin_theta[prev]) - 1.0;
                sine[l] = det / (sin_theta[next] * sin_theta[prev]);
            }
            for l in 0..3 {
                let (next, prev) = ((l + 1) % 3, (l + 2) % 3);
                row[c[l]] += (theta[l] - cosine[next] * theta[prev] - cosine[prev] * theta[next])
                    / (s.r[c[l]] * sin_theta[next] * sine[prev]);
            }
        }
        let total: f64 = row.iter().sum();
        row.iter_mut().for_each(|w| *w /= total);
        Location {
            winding: solid_angle_sum / (4.0 * PI),
            distance: f64::NAN,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::cuboid;

    fn weights(cage: &Mesh, x: DVec3) -> Vec<f64> {
        let m = MvcCage::new(cage, 1.0);
        let mut row = vec![0.0; cage.positions().len()];
        m.coordinates(x, &mut row, &mut m.scratch());
        row
    }

    fn combine(cage: &Mesh, row: &[f64]) -> DVec3 {
        cage.positions()
            .iter()
            .zip(row)
            .map(|(p, w)| DVec3::from(*p) * *w)
            .sum()
    }

    #[test]
    fn a_box_reproduces_points_inside_on_and_outside() {
        let cage = cuboid([-1.0, -0.5, -2.0], [1.5, 2.0, 1.0]);
        for x in [
            DVec3::new(0.1, 0.2, 0.3),
            DVec3::new(1.5, 0.2, 0.3),  // on a face
            DVec3::new(1.5, 2.0, 0.3),  // on an edge
            DVec3::new(1.5, 2.0, 1.0),  // at a vertex
            DVec3::new(3.0, 0.2, -0.3), // outside
            DVec3::new(1.5 - 1e-7, 0.2, 0.3),
        ] {
            let row = weights(&cage, x);
            let sum: f64 = row.iter().sum();
            assert!((sum - 1.0).abs() < 1e-12, "{x}: sum {sum}");
            let back = combine(&cage, &row);
            assert!((back - x).length() < 1e-9, "{x} gave {back}");
        }
    }

    #[test]
    fn the_weights_are_continuous_at_a_face() {
        let cage = cuboid([0.0; 3], [1.0; 3]);
        let on = weights(&cage, DVec3::new(1.0, 0.3, 0.6));
        for depth in [1e-6, 1e-8] {
            let near = weights(&cage, DVec3::new(1.0 - depth, 0.3, 0.6));
            for (k, (a, b)) in on.iter().zip(&near).enumerate() {
                assert!(
                    b.is_finite() && (a - b).abs() < 1e-4,
                    "depth {depth}, vertex {k}: {a} vs {b}"
                );
            }
        }
    }
}
