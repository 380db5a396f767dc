//! Green coordinates in 3D (Lipman, Levin, Cohen-Or, *Green coordinates*, SIGGRAPH 2008,
//! section 4 and the appendix).
//!
//! For a point eta inside a closed cage with outward normals, the vertex coordinates are the
//! double-layer integrals of the hat functions, phi_i = int Gamma_i dG/dn, and the face-normal
//! coordinates the single-layer integrals psi_j = -int_{t_j} G, with G(x, eta) =
//! -1 / (4 pi |x - eta|). A pose is then eta' = sum phi_i v'_i + sum psi_j s_j n'_j.
//!
//! The paper's appendix evaluates these integrals face by face with six calls of `GCTriInt`
//! (the integral of 1/|x - eta| over a triangle with a corner at the projection of eta). This
//! module computes the same integrals from their classical closed forms, arranged by edge:
//! - psi_j = (1 / 4 pi) (sum_e t_e log_e - h omega), the potential of a flat triangle (Wilton et
//!   al. 1984): t_e the in-plane distance from eta's projection to edge e, h eta's height under
//!   the face, omega the face's signed solid angle (Van Oosterom and Strackee 1983), log_e =
//!   ln((s+ + R+) / (s- + R-)) the integral of 1/r along the edge;
//! - the face's share of phi_i is q_i.J / q_i.(v_i - eta), the hat function of corner i being
//!   linear and q_i normal to the plane through eta and the opposite edge, with
//!   J = (h / 4 pi) (omega n - sum_e m_e log_e) (the divergence theorem in the plane, m_e the
//!   edge's outward normal in the face's plane); h cancels, so a point in a face's plane needs
//!   no special case.
//!
//! log_e is the same for both faces along an edge, so it is computed once per point and edge.
//! The unit tests hold the closed forms against brute-force quadrature of the integrals, and
//! the reproduction of a similarity (the paper's section 4.2) is tested on boxes and on real
//! cages.
//!
//! While debugging, a transcription of the appendix's `GCTriInt` as we read it gave psi off by
//! half the height for some faces; the quadrature is the reference here, not that reading.

use super::Location;
use crate::mesh::Mesh;
use glam::DVec3;
use std::collections::HashMap;
use std::f64::consts::PI;

/// One face of the rest cage, with what does not depend on the point.
struct Face {
    /// Its corners, as in the cage.
    corners: [u32; 3],
    /// Its edges: edge `l` goes from corner `l` to corner `l + 1`.
    edges: [u32; 3],
    /// Its outward unit normal.
    normal: DVec3,
    /// For each edge, the unit normal in the face's plane pointing away from the face.
    outward: [DVec3; 3],
    /// Its area, in square model units.
    area: f64,
}

/// An undirected edge of the rest cage.
struct Edge {
    /// Its ends, in the direction the first face met goes.
    ends: [u32; 2],
    /// Unit vector from `ends[0]` to `ends[1]`.
    direction: DVec3,
    /// Length, in model units.
    length: f64,
}

/// The rest cage, prepared for the coordinates of many points.
pub(crate) struct GreenCage {
    vertices: Vec<DVec3>,
    edges: Vec<Edge>,
    faces: Vec<Face>,
}

/// Per-point working arrays, reused across points.
pub(crate) struct Scratch {
    /// Vertex minus point.
    d: Vec<DVec3>,
    /// Distance from the point to each vertex.
    r: Vec<f64>,
    /// Per edge: ln((s+ + R+) / (s- + R-)).
    log: Vec<f64>,
    /// Per edge: d_a x d_b.
    cross: Vec<DVec3>,
}

impl GreenCage {
    /// Prepares `cage`, which must be closed, oriented outward and free of degenerate faces
    /// (checked by the caller).
    pub(crate) fn new(cage: &Mesh) -> GreenCage {
        let vertices: Vec<DVec3> = cage.positions().iter().map(|&p| DVec3::from(p)).collect();
        let mut edges = Vec::new();
        let mut index: HashMap<(u32, u32), u32> = HashMap::new();
        let faces = cage
            .triangles()
            .iter()
            .map(|&corners| {
                let p = corners.map(|i| vertices[i as usize]);
                let doubled = (p[1] - p[0]).cross(p[2] - p[0]);
                let normal = doubled.normalize();
                let mut face_edges = [0; 3];
                let mut outward = [DVec3::ZERO; 3];
                for l in 0..3 {
                    let (a, b) = (corners[l], corners[(l + 1) % 3]);
                    face_edges[l] = *index.entry((a.min(b), a.max(b))).or_insert_with(|| {
                        let v = vertices[b as usize] - vertices[a as usize];
                        edges.push(Edge {
                            ends: [a, b],
                            direction: v.normalize(),
                            length: v.length(),
                        });
                        edges.len() as u32 - 1
                    });
                    outward[l] = (p[(l + 1) % 3] - p[l]).normalize().cross(normal);
                }
                Face {
                    corners,
                    edges: face_edges,
                    normal,
                    outward,
                    area: 0.5 * doubled.length(),
                }
            })
            .collect();
        GreenCage {
            vertices,
            edges,
            faces,
        }
    }

    /// Vertex count and face count: the lengths of phi and psi.
    pub(crate) fn counts(&self) -> (usize, usize) {
        (self.vertices.len(), self.faces.len())
    }

    /// Working arrays for [`GreenCage::coordinates`].
    pub(crate) fn scratch(&self) -> Scratch {
        Scratch {
            d: vec![DVec3::ZERO; self.vertices.len()],
            r: vec![0.0; self.vertices.len()],
            log: vec![0.0; self.edges.len()],
            cross: vec![DVec3::ZERO; self.edges.len()],
        }
    }

    /// Writes phi (one per cage vertex) then psi (one per cage face) of `eta` into `row`, and
    /// tells where `eta` lies. The values are meaningful only for a point strictly inside.
    pub(crate) fn coordinates(&self, eta: DVec3, row: &mut [f64], s: &mut Scratch) -> Location {
        let (nv, _) = self.counts();
        let (phi, psi) = row.split_at_mut(nv);
        phi.fill(0.0);
        for (i, v) in self.vertices.iter().enumerate() {
            s.d[i] = *v - eta;
            s.r[i] = s.d[i].length();
        }
        let mut distance = f64::INFINITY;
        for (e, edge) in self.edges.iter().enumerate() {
            let [a, b] = edge.ends.map(|i| i as usize);
            let (da, db) = (s.d[a], s.d[b]);
            let cross = da.cross(db);
            let r0_squared = cross.length_squared() / (edge.length * edge.length);
            let (s_minus, s_plus) = (da.dot(edge.direction), db.dot(edge.direction));
            s.cross[e] = cross;
            s.log[e] = edge_log(s_minus, s_plus, s.r[a], s.r[b], r0_squared);
            // Distance to the segment: an end, or the foot of the perpendicular.
            let to_edge = if s_minus >= 0.0 {
                s.r[a]
            } else if s_plus <= 0.0 {
                s.r[b]
            } else {
                r0_squared.sqrt()
            };
            distance = distance.min(to_edge);
        }
        let mut solid_angle_sum = 0.0;
        for (j, face) in self.faces.iter().enumerate() {
            let c = face.corners.map(|i| i as usize);
            let d = c.map(|i| s.d[i]);
            // Signed height of the face's plane above eta, along the outward normal.
            let height = d[0].dot(face.normal);
            let omega = solid_angle(d, c.map(|i| s.r[i]));
            solid_angle_sum += omega;
            let mut inside_edges = true;
            let mut log_sum = 0.0;
            let mut in_plane = DVec3::ZERO;
            for ((corner, outward), &e) in d.iter().zip(&face.outward).zip(&face.edges) {
                // The in-plane distance from eta's projection to edge l (from corner l).
                let t0 = corner.dot(*outward);
                inside_edges &= t0 >= 0.0;
                log_sum += t0 * s.log[e as usize];
                in_plane += *outward * s.log[e as usize];
            }
            if inside_edges {
                distance = distance.min(height.abs());
            }
            // psi_j = (1 / 4 pi) int_t 1 / |x - eta|: the edges' terms less |height| times the
            // solid angle (height and signed solid angle share their sign).
            psi[j] = (log_sum - height * omega) / (4.0 * PI);
            // phi: the hat function of corner l is q.(x - eta) / q.d_l on the face, q normal to
            // the plane through eta and the opposite edge, so its double layer is q.J / q.d_l
            // with J = (height / 4 pi) int_t (x - eta) / |x - eta|^3 = (height / 4 pi)
            // (omega n - sum_edges m_e log_e) (divergence theorem in the plane), and
            // q.d_l = 2 area height: the heights cancel, no division by a vanishing height.
            let j_over_height = face.normal * omega - in_plane;
            for l in 0..3 {
                let opposite = face.edges[(l + 1) % 3] as usize;
                let q = if self.edges[opposite].ends[0] == face.corners[(l + 1) % 3] {
                    s.cross[opposite]
                } else {
                    -s.cross[opposite]
                };
                phi[c[l]] += q.dot(j_over_height) / (8.0 * PI * face.area);
            }
        }
        Location {
            winding: solid_angle_sum / (4.0 * PI),
            distance,
        }
    }
}

/// The logarithm of an edge, ln((s+ + R+) / (s- + R-)), where s- and s+ are the ends' positions
/// along the edge from the foot of the point's perpendicular, R- and R+ their distances to the
/// point and r0 the point's distance to the edge's line. Each case avoids the cancellation in
/// s + R when s is negative, through (R + s)(R - s) = r0^2.
fn edge_log(s_minus: f64, s_plus: f64, r_minus: f64, r_plus: f64, r0_squared: f64) -> f64 {
    if s_minus >= 0.0 {
        ((s_plus + r_plus) / (s_minus + r_minus)).ln()
    } else if s_plus <= 0.0 {
        ((r_minus - s_minus) / (r_plus - s_plus)).ln()
    } else {
        ((s_plus + r_plus) * (r_minus - s_minus) / r0_squared).ln()
    }
}

/// The signed solid angle of the triangle `d` (corners relative to the point, `r` their
/// lengths) seen from the point: positive when the point is behind it (on the side its
/// normal points away from), in (-2 pi, 2 pi). Van Oosterom and Strackee's formula.
pub(crate) fn solid_angle(d: [DVec3; 3], r: [f64; 3]) -> f64 {
    let det = d[0].dot(d[1].cross(d[2]));
    let denominator =
        r[0] * r[1] * r[2] + d[0].dot(d[1]) * r[2] + d[0].dot(d[2]) * r[1] + d[1].dot(d[2]) * r[0];
    2.0 * det.atan2(denominator)
}

/// The per-face stretch factors of a pose (the paper's s_j for 3D): with u, v the edge vectors
/// b - a, c - a of the rest face and u', v' of the posed one,
/// s = sqrt(|u'|^2 |v|^2 - 2 (u'.v')(u.v) + |v'|^2 |u|^2) / (sqrt(8) area). Multiplied by the
/// posed unit normal, per face.
pub(crate) fn scaled_normals(rest: &Mesh, posed: &Mesh) -> Vec<DVec3> {
    let (p, q) = (rest.positions(), posed.positions());
    rest.triangles()
        .iter()
        .map(|t| {
            let corners = |x: &[[f64; 3]]| t.map(|i| DVec3::from(x[i as usize]));
            let [a, b, c] = corners(p);
            let [a2, b2, c2] = corners(q);
            let (u, v, u2, v2) = (b - a, c - a, b2 - a2, c2 - a2);
            let area = 0.5 * u.cross(v).length();
            let stretch = (u2.length_squared() * v.length_squared() - 2.0 * u2.dot(v2) * u.dot(v)
                + v2.length_squared() * u.length_squared())
            .max(0.0)
            .sqrt()
                / (8f64.sqrt() * area);
            u2.cross(v2).normalize_or_zero() * stretch
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::cuboid;

    /// phi and psi of `eta` by brute force: the integrals of the hat functions times the
    /// double layer w / (4 pi r^3), and of 1 / (4 pi r), by the midpoint rule on each face
    /// cut into `n`^2 triangles.
    fn quadrature(cage: &Mesh, eta: DVec3, n: usize) -> Vec<f64> {
        let nv = cage.positions().len();
        let mut row = vec![0.0; nv + cage.triangles().len()];
        for (j, t) in cage.triangles().iter().enumerate() {
            let v = t.map(|i| DVec3::from(cage.positions()[i as usize]));
            let (e1, e2) = (v[1] - v[0], v[2] - v[0]);
            let normal = e1.cross(e2).normalize();
            let cell = 0.5 * e1.cross(e2).length() / (n * n) as f64;
            let mut add = |a: f64, b: f64| {
                let x = v[0] + e1 * a + e2 * b;
                let r = (x - eta).length();
                let double_layer = (x - eta).dot(normal) / (4.0 * PI * r.powi(3));
                for (l, hat) in [1.0 - a - b, a, b].into_iter().enumerate() {
                    row[t[l] as usize] += hat * double_layer * cell;
                }
                row[nv + j] += cell / (4.0 * PI * r);
            };
            let step = 1.0 / n as f64;
            for i in 0..n {
                for k in 0..n - i {
                    let (a, b) = (i as f64 * step, k as f64 * step);
                    add(a + step / 3.0, b + step / 3.0);
                    if k + 1 < n - i {
                        add(a + 2.0 * step / 3.0, b + 2.0 * step / 3.0);
                    }
                }
            }
        }
        row
    }

    fn ours(cage: &Mesh, eta: DVec3) -> (Vec<f64>, Location) {
        let g = GreenCage::new(cage);
        let (nv, nf) = g.counts();
        let mut row = vec![0.0; nv + nf];
        let location = g.coordinates(eta, &mut row, &mut g.scratch());
        (row, location)
    }

    #[test]
    fn the_closed_forms_are_the_integrals() {
        let cage = cuboid([-1.0, -0.5, -2.0], [1.5, 2.0, 1.0]);
        for eta in [
            DVec3::new(0.1, 0.2, 0.3),
            DVec3::new(1.4, -0.4, 0.9),
            DVec3::new(-0.9, 1.9, -1.9),
        ] {
            let (got, _) = ours(&cage, eta);
            let want = quadrature(&cage, eta, 300);
            for (k, (g, w)) in got.iter().zip(&want).enumerate() {
                assert!((g - w).abs() < 1e-4, "point {eta}, entry {k}: {g} vs {w}");
            }
        }
    }

    #[test]
    fn a_box_reproduces_its_inner_points() {
        let cage = cuboid([-1.0, -0.5, -2.0], [1.5, 2.0, 1.0]);
        let (nv, _) = (8, 12);
        for eta in [DVec3::new(0.1, 0.2, 0.3), DVec3::new(1.4999, -0.4, 0.9)] {
            let (row, location) = ours(&cage, eta);
            assert!((location.winding - 1.0).abs() < 1e-12, "{location:?}");
            let sum: f64 = row[..nv].iter().sum();
            assert!((sum - 1.0).abs() < 1e-12, "sum of phi {sum}");
            let normals = scaled_normals(&cage, &cage);
            let back: DVec3 = (0..nv)
                .map(|i| DVec3::from(cage.positions()[i]) * row[i])
                .sum::<DVec3>()
                + normals
                    .iter()
                    .zip(&row[nv..])
                    .map(|(n, p)| *n * *p)
                    .sum::<DVec3>();
            assert!((back - eta).length() < 1e-12, "{eta} gave {back}");
        }
    }

    #[test]
    fn outside_points_have_winding_zero() {
        let cage = cuboid([0.0; 3], [1.0; 3]);
        let (_, location) = ours(&cage, DVec3::new(2.0, 0.5, 0.5));
        assert!(location.winding.abs() < 1e-12, "{location:?}");
        assert!((location.distance - 1.0).abs() < 1e-12, "{location:?}");
    }
}
