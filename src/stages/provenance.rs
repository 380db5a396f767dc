//! Provenance of the cage: which solids (and so which OBBs of the tree) each cage vertex lies
//! on, and which solid's face carries each cage triangle. Measured geometrically on the final
//! cage, so it holds after the mesh improvement too: a triangle the improvement tilted off every
//! solid face has none, and so has a vertex it put on an edge it had flipped or moved toward
//! the model (tightening); every vertex still has a nearest solid.

use crate::mesh::Mesh;
use crate::stages::merge::Solid;
use glam::DVec3;
use serde::Serialize;

/// Per-vertex and per-triangle provenance; indices are into the cage's solids.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Provenance {
    /// For each cage vertex, the solids on whose surface it lies.
    pub vertex_solids: Vec<Vec<u32>>,
    /// For each cage vertex, the solid whose surface is nearest to it (the first of
    /// `vertex_solids` when there are any).
    pub nearest_solid: Vec<u32>,
    /// For each cage triangle, the solid whose surface triangle it lies in, if any.
    pub face_solid: Vec<Option<u32>>,
}

/// Closest distance from `p` to triangle `t`.
fn distance_to_triangle(p: DVec3, t: &[DVec3; 3]) -> f64 {
    let (a, b, c) = (t[0], t[1], t[2]);
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return p.distance(a);
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return p.distance(b);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return p.distance(a + ab * (d1 / (d1 - d3)));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return p.distance(c);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return p.distance(a + ac * (d2 / (d2 - d6)));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        return p.distance(b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))));
    }
    let denom = 1.0 / (va + vb + vc);
    p.distance(a + ab * (vb * denom) + ac * (vc * denom))
}

/// Measures the provenance of `cage` against the `solids` it was made from (ours; the paper
/// keeps none). A point counts as on a surface within `tolerance` (model units).
pub fn provenance(cage: &Mesh, solids: &[Solid], tolerance: f64) -> Provenance {
    let surfaces: Vec<Vec<[DVec3; 3]>> = solids
        .iter()
        .map(|s| {
            let p = s.shape.points();
            s.shape
                .triangles()
                .iter()
                .map(|t| t.map(|i| p[i as usize]))
                .collect()
        })
        .collect();
    let point = |i: u32| DVec3::from_array(cage.positions()[i as usize]);
    let on = |p: DVec3, tri: &[DVec3; 3]| distance_to_triangle(p, tri) <= tolerance;
    let vertex_solids: Vec<Vec<u32>> = (0..cage.positions().len() as u32)
        .map(|v| {
            let p = point(v);
            (0..surfaces.len() as u32)
                .filter(|&s| surfaces[s as usize].iter().any(|t| on(p, t)))
                .collect()
        })
        .collect();
    let nearest_solid = vertex_solids
        .iter()
        .enumerate()
        .map(|(v, on)| {
            on.first().copied().unwrap_or_else(|| {
                let p = point(v as u32);
                let gap = |s: &Vec<[DVec3; 3]>| {
                    s.iter()
                        .map(|t| distance_to_triangle(p, t))
                        .fold(f64::INFINITY, f64::min)
                };
                (0..surfaces.len() as u32)
                    .min_by(|&a, &b| {
                        gap(&surfaces[a as usize]).total_cmp(&gap(&surfaces[b as usize]))
                    })
                    .unwrap_or(0)
            })
        })
        .collect();
    let face_solid = cage
        .triangles()
        .iter()
        .map(|t| {
            let corners = t.map(point);
            let centroid = (corners[0] + corners[1] + corners[2]) / 3.0;
            // The triangle lies in a solid's face when its corners and centroid are all on one
            // plane of that solid and the centroid is on its surface.
            (0..surfaces.len() as u32).find(|&s| {
                surfaces[s as usize].iter().any(|tri| {
                    let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize_or_zero();
                    corners
                        .iter()
                        .all(|&c| (c - tri[0]).dot(n).abs() <= tolerance)
                        && on(centroid, tri)
                })
            })
        })
        .collect();
    Provenance {
        vertex_solids,
        nearest_solid,
        face_solid,
    }
}

impl Provenance {
    /// This provenance with its solid indices shifted by `solids`, for a cage whose solids come
    /// after that many others'.
    pub(crate) fn shifted(&self, solids: u32) -> Provenance {
        Provenance {
            vertex_solids: self
                .vertex_solids
                .iter()
                .map(|s| s.iter().map(|&i| i + solids).collect())
                .collect(),
            nearest_solid: self.nearest_solid.iter().map(|&i| i + solids).collect(),
            face_solid: self
                .face_solid
                .iter()
                .map(|f| f.map(|i| i + solids))
                .collect(),
        }
    }
}

impl std::ops::AddAssign<Provenance> for Provenance {
    /// Adds the provenance of another cage (shifted to the joined solids), whose vertices and
    /// triangles come after this one's.
    fn add_assign(&mut self, other: Provenance) {
        self.vertex_solids.extend(other.vertex_solids);
        self.nearest_solid.extend(other.nearest_solid);
        self.face_solid.extend(other.face_solid);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::obb::Obb;
    use crate::stages::merge::Shape;
    use crate::stages::union::union_solids;

    #[test]
    fn the_faces_of_two_unit_boxes_know_their_box() {
        let boxes = [
            Obb {
                axes: [DVec3::X, DVec3::Y, DVec3::Z],
                lo: [0.0; 3],
                hi: [2.0, 1.0, 1.0],
            },
            Obb {
                axes: [DVec3::X, DVec3::Y, DVec3::Z],
                lo: [1.0, 0.5, 0.0],
                hi: [3.0, 3.0, 1.0],
            },
        ];
        let solids: Vec<Solid> = boxes
            .iter()
            .enumerate()
            .map(|(i, &b)| Solid {
                shape: Shape::Box(b),
                leaves: vec![i],
                fills: Vec::new(),
            })
            .collect();
        let shapes: Vec<Shape> = solids.iter().map(|s| s.shape.clone()).collect();
        let shell = union_solids(&shapes, 1).unwrap();
        let p = provenance(&shell.mesh, &solids, 1e-9);
        for (f, t) in shell.mesh.triangles().iter().enumerate() {
            let c = t.iter().fold(DVec3::ZERO, |s, &i| {
                s + DVec3::from_array(shell.mesh.positions()[i as usize])
            }) / 3.0;
            // Faces with y below 0.5 or x below 1 can only be the first box's.
            if c.y < 0.5 || c.x < 1.0 {
                assert_eq!(p.face_solid[f], Some(0), "face {f} at {c}");
            } else if c.y > 1.0 || c.x > 2.0 {
                assert_eq!(p.face_solid[f], Some(1), "face {f} at {c}");
            }
            assert!(p.face_solid[f].is_some(), "face {f} at {c} has no solid");
        }
        let crossing = shell
            .mesh
            .positions()
            .iter()
            .position(|&q| q == [2.0, 0.5, 0.0])
            .unwrap();
        assert_eq!(
            p.vertex_solids[crossing],
            vec![0, 1],
            "a crossing vertex lies on both boxes"
        );
    }

    #[test]
    fn point_triangle_distance_covers_its_regions() {
        let t = [DVec3::ZERO, DVec3::X, DVec3::Y];
        assert_eq!(distance_to_triangle(DVec3::new(0.25, 0.25, 2.0), &t), 2.0);
        assert_eq!(distance_to_triangle(DVec3::new(-1.0, 0.0, 0.0), &t), 1.0);
        assert!(
            (distance_to_triangle(DVec3::new(1.0, 1.0, 0.0), &t) - 0.5f64.sqrt()).abs() < 1e-15
        );
        assert_eq!(distance_to_triangle(DVec3::new(0.5, -2.0, 0.0), &t), 2.0);
    }
}
