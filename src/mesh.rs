//! The one validated triangle-mesh type shared by every stage.

use thiserror::Error;

/// A problem with the arrays handed to [`Mesh::new`].
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MeshError {
    /// A coordinate is NaN or infinite.
    #[error("vertex {index} has a non-finite coordinate ({value})")]
    NonFinite {
        /// The vertex (index into `positions`).
        index: usize,
        /// The offending coordinate.
        value: f64,
    },
    /// A triangle names a vertex that does not exist.
    #[error("triangle {triangle} refers to vertex {vertex}, but there are only {count} vertices")]
    IndexOutOfRange {
        /// The triangle (index into `triangles`).
        triangle: usize,
        /// The index it names.
        vertex: u32,
        /// The number of vertices.
        count: usize,
    },
    /// `positions` is empty.
    #[error("the mesh has no vertices")]
    Empty,
}

/// A triangle mesh (or, with no triangles, a point cloud).
///
/// `positions` has one `[x, y, z]` per vertex, in model units (whatever unit the file used);
/// `triangles` has three vertex indices per face, counter-clockwise seen from outside for an
/// oriented closed mesh. Built only through [`Mesh::new`], so every coordinate is finite and
/// every index is in range.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    positions: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Checks the arrays and wraps them: coordinates finite, indices in range, at least one vertex.
    pub fn new(positions: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Result<Mesh, MeshError> {
        if positions.is_empty() {
            return Err(MeshError::Empty);
        }
        for (index, p) in positions.iter().enumerate() {
            if let Some(&value) = p.iter().find(|c| !c.is_finite()) {
                return Err(MeshError::NonFinite { index, value });
            }
        }
        let count = positions.len();
        for (triangle, t) in triangles.iter().enumerate() {
            if let Some(&vertex) = t.iter().find(|&&v| v as usize >= count) {
                return Err(MeshError::IndexOutOfRange {
                    triangle,
                    vertex,
                    count,
                });
            }
        }
        Ok(Mesh {
            positions,
            triangles,
        })
    }

    /// Builds a mesh from flat arrays (3 coordinates per vertex, 3 indices per triangle), as
    /// the C++ bridge returns them; trailing partial entries are dropped. Checked as in
    /// [`Mesh::new`].
    pub fn from_flat(positions: &[f64], triangles: &[u32]) -> Result<Mesh, MeshError> {
        Mesh::new(
            positions
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect(),
            triangles
                .chunks_exact(3)
                .map(|t| [t[0], t[1], t[2]])
                .collect(),
        )
    }

    /// The same triangles with each position mapped by `f`, checked as in [`Mesh::new`].
    pub fn map_positions(&self, f: impl FnMut([f64; 3]) -> [f64; 3]) -> Result<Mesh, MeshError> {
        Mesh::new(
            self.positions.iter().copied().map(f).collect(),
            self.triangles.clone(),
        )
    }

    /// The positions as one flat array, `[x0, y0, z0, x1, ...]`, as the C++ bridge takes them.
    pub fn flat_positions(&self) -> Vec<f64> {
        self.positions.iter().flatten().copied().collect()
    }

    /// The triangles as one flat array, 3 indices per triangle, as the C++ bridge takes them.
    pub fn flat_triangles(&self) -> Vec<u32> {
        self.triangles.iter().flatten().copied().collect()
    }

    /// Vertex positions, one `[x, y, z]` each.
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.positions
    }

    /// Triangles, three vertex indices each.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// True when the file had no faces: the input is a point cloud.
    pub fn is_point_cloud(&self) -> bool {
        self.triangles.is_empty()
    }

    /// Signed volume enclosed by the triangles, in cubic model units (positive for a closed
    /// mesh oriented outward; meaningless for an open one).
    pub fn signed_volume(&self) -> f64 {
        let p = &self.positions;
        self.triangles
            .iter()
            .map(|t| {
                let (a, b, c) = (p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
                a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                    + a[2] * (b[0] * c[1] - b[1] * c[0])
            })
            .sum::<f64>()
            / 6.0
    }

    /// Each undirected edge `(a, b)`, `a <= b`, with how many triangles run it from `a` to `b`
    /// and how many from `b` to `a`, in edge order. A triangle that repeats a vertex gives an
    /// edge `(a, a)`, counted as run from `a` to `a`.
    pub(crate) fn edge_uses(&self) -> std::collections::BTreeMap<(u32, u32), [usize; 2]> {
        let mut uses = std::collections::BTreeMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                uses.entry((a.min(b), a.max(b))).or_insert([0; 2])[usize::from(a > b)] += 1;
            }
        }
        uses
    }

    /// For each vertex, the smallest vertex index of its connected component (vertices joined
    /// by triangles; a vertex no triangle uses is its own component).
    pub fn vertex_components(&self) -> Vec<u32> {
        let mut parent: Vec<u32> = (0..self.positions.len() as u32).collect();
        fn find(p: &mut [u32], mut x: u32) -> u32 {
            while p[x as usize] != x {
                p[x as usize] = p[p[x as usize] as usize];
                x = p[x as usize];
            }
            x
        }
        for t in &self.triangles {
            for k in 1..3 {
                let (a, b) = (find(&mut parent, t[0]), find(&mut parent, t[k]));
                if a != b {
                    parent[a.max(b) as usize] = a.min(b);
                }
            }
        }
        (0..parent.len() as u32)
            .map(|v| find(&mut parent, v))
            .collect()
    }

    /// The centroid of the solid a closed outward surface bounds (each triangle's tetrahedron
    /// with the origin, weighted by its signed volume), in model units; `None` when that volume
    /// is zero.
    pub fn volume_centroid(&self) -> Option<[f64; 3]> {
        let p = &self.positions;
        let (mut sum, mut volume) = ([0.0; 3], 0.0);
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| p[i as usize]);
            let v = (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0]))
                / 6.0;
            for k in 0..3 {
                sum[k] += (a[k] + b[k] + c[k]) / 4.0 * v;
            }
            volume += v;
        }
        (volume != 0.0).then(|| sum.map(|s| s / volume))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::cuboid;

    #[test]
    fn components_are_named_by_their_smallest_vertex() {
        // Triangles (3, 1, 4) and (0, 2, 5); vertex 6 is used by none.
        let mesh = Mesh::new(vec![[0.0; 3]; 7], vec![[3, 1, 4], [0, 2, 5]]).unwrap();
        assert_eq!(mesh.vertex_components(), [0, 1, 0, 1, 1, 0, 6]);
    }

    #[test]
    fn a_box_has_its_centre_as_centroid() {
        let c = cuboid([1.0, 0.0, 0.0], [2.0, 4.0, 2.0])
            .volume_centroid()
            .unwrap();
        for (got, want) in c.iter().zip([1.5, 2.0, 1.0]) {
            assert!((got - want).abs() < 1e-12, "{c:?}");
        }
        let flat = Mesh::new(
            vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            vec![[0, 1, 2]],
        );
        assert_eq!(flat.unwrap().volume_centroid(), None);
    }
}
