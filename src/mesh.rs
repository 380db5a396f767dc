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
    /// A coordinate is beyond [`MAX_COORDINATE`], or other than 0 and under
    /// [`MIN_COORDINATE`], in magnitude.
    #[error("vertex {index} has coordinate {value:e}, {}", range_hint(*.value))]
    OutOfRange {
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

/// The largest coordinate magnitude of any mesh (ours), in model units. The exact kernel's
/// filters and our own figures (volumes, distances, the weights) compute products of up to six
/// coordinates in `f64`; with every coordinate within 1e50 none of them passes 1e300, so none
/// overflows to infinity, which the exact kernel cannot take (it raised SIGFPE on a cage
/// vertex at 1.8e307). Models from 1e-40 to 1e40 across work alike.
pub const MAX_COORDINATE: f64 = 1e50;

/// The smallest size (longest edge of the initial box) of a model the pipeline or the checks
/// take (ours), in model units: below it, the squared lengths and volumes the stages compute
/// fall under `f64`'s normal range (1e-308) and lose their digits. The mirror of
/// [`MAX_COORDINATE`].
pub const MIN_SIZE: f64 = 1e-50;

/// The smallest magnitude of a coordinate other than zero (ours). A vertex at 1e-320 beside
/// one at 0 (found by the fuzz harness) made an edge whose squared length underflows to zero,
/// and the shrink flow's NaN from it reached the exact kernel (SIGFPE). Two distinct
/// coordinates of at least 1e-100 differ by at least 1e-116, whose square (1e-232) is still a
/// normal `f64`; models 1e-48 across keep their small coordinates, and rounding noise, such as
/// the 1.2e-16 of `sin(pi)`, is far above it.
pub const MIN_COORDINATE: f64 = 1e-100;

/// True when `value` is 0, or finite with a magnitude from [`MIN_COORDINATE`] to
/// [`MAX_COORDINATE`]: a coordinate every stage can compute with.
pub fn in_range(value: f64) -> bool {
    value == 0.0 || (MIN_COORDINATE..=MAX_COORDINATE).contains(&value.abs())
}

/// What a coordinate out of [`in_range`] should be instead, for the error messages.
pub fn range_hint(value: f64) -> &'static str {
    if value.abs() > MAX_COORDINATE {
        "beyond the +-1e50 the exact checks compute safely in; scale the mesh down"
    } else {
        "other than 0 but under the 1e-100 the exact checks compute safely at; write it as 0"
    }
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
    /// Checks the arrays and wraps them: coordinates finite and [`in_range`], indices in range,
    /// at least one vertex.
    pub fn new(positions: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Result<Mesh, MeshError> {
        if positions.is_empty() {
            return Err(MeshError::Empty);
        }
        for (index, p) in positions.iter().enumerate() {
            if let Some(&value) = p.iter().find(|c| !c.is_finite()) {
                return Err(MeshError::NonFinite { index, value });
            }
            if let Some(&value) = p.iter().find(|&&c| !in_range(c)) {
                return Err(MeshError::OutOfRange { index, value });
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
    pub fn flat_positions(&self) -> &[f64] {
        self.positions.as_flattened()
    }

    /// The triangles as one flat array, 3 indices per triangle, as the C++ bridge takes them.
    pub fn flat_triangles(&self) -> &[u32] {
        self.triangles.as_flattened()
    }

    /// Vertex positions, one `[x, y, z]` each.
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.positions
    }

    /// Triangles, three vertex indices each.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// The axis-aligned bounding box of the vertices: `[lo, hi]`, per axis the smallest and
    /// the largest coordinate.
    pub fn bounds(&self) -> [[f64; 3]; 2] {
        let mut b = [[f64::INFINITY; 3], [f64::NEG_INFINITY; 3]];
        for p in &self.positions {
            for k in 0..3 {
                b[0][k] = b[0][k].min(p[k]);
                b[1][k] = b[1][k].max(p[k]);
            }
        }
        b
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
    pub(crate) fn edge_uses(&self) -> Vec<((u32, u32), [usize; 2])> {
        // The uses of each direction as keys of their ends (smaller first), each list sorted
        // so that an edge's uses are a run, and the two merged in key order (two sorts of
        // plain integers are several times faster than a map, and faster than one sort of
        // tuples, on a dense model). A loop a -> a counts as forward.
        let key = |a: u32, b: u32| (u64::from(a) << 32) | u64::from(b);
        let (mut forward, mut backward) = (Vec::new(), Vec::new());
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                if a > b {
                    backward.push(key(b, a));
                } else {
                    forward.push(key(a, b));
                }
            }
        }
        forward.sort_unstable();
        backward.sort_unstable();
        let ends = |k: u64| ((k >> 32) as u32, k as u32);
        let run = |v: &[u64], i: usize| v[i..].iter().take_while(|&&x| x == v[i]).count();
        let (mut i, mut j) = (0, 0);
        let mut uses = Vec::new();
        while i < forward.len() || j < backward.len() {
            let next = match (forward.get(i), backward.get(j)) {
                (Some(&f), Some(&b)) => f.min(b),
                (Some(&f), None) => f,
                (None, Some(&b)) => b,
                (None, None) => unreachable!("the loop ends when both lists are done"),
            };
            let n = [
                if forward.get(i) == Some(&next) {
                    run(&forward, i)
                } else {
                    0
                },
                if backward.get(j) == Some(&next) {
                    run(&backward, j)
                } else {
                    0
                },
            ];
            i += n[0];
            j += n[1];
            uses.push((ends(next), n));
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

    /// The genus of the surface (ours): its number of handles, summed over its pieces, or
    /// `None` for a point cloud. For a closed oriented 2-manifold (every cage) each connected
    /// component of genus `g` has Euler characteristic `V - E + F = 2 - 2g`.
    ///
    /// Models may be open or non-manifold, so the surface is first cut into manifold pieces:
    /// an edge that does not have exactly two triangles is cut into one boundary edge per
    /// triangle, and a vertex whose triangles form several fans (a pinch, such as the cow's)
    /// becomes one vertex per fan. Each piece, a surface with `b` boundary loops, has the genus
    /// of the closed surface that capping each loop with a disk gives: `(2 - chi - b) / 2`,
    /// rounded down (a non-orientable piece has half-integer `(2 - chi - b) / 2`). Triangles
    /// that repeat a vertex are skipped. So a pinch or a non-manifold edge never counts as a
    /// handle, and a hole in an open surface is not one either.
    pub fn genus(&self) -> Option<usize> {
        if self.is_point_cloud() {
            return None;
        }
        let tris: Vec<[u32; 3]> = self
            .triangles
            .iter()
            .copied()
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[2] != t[0])
            .collect();
        // Each undirected edge with the triangles that use it; runs of equal edges are uses.
        let mut uses: Vec<(u32, u32, u32)> = tris
            .iter()
            .enumerate()
            .flat_map(|(t, tri)| {
                (0..3).map(move |k| {
                    let (a, b) = (tri[k], tri[(k + 1) % 3]);
                    (a.min(b), a.max(b), t as u32)
                })
            })
            .collect();
        uses.sort_unstable();
        let corner = |t: u32, v: u32| {
            let k = tris[t as usize]
                .iter()
                .position(|&x| x == v)
                .expect("a corner");
            3 * t as usize + k
        };
        // Corners joined across manifold edges are the fans (the vertices of the cut surface);
        // triangles joined across them are its pieces. Every other use is a cut edge.
        let mut fans = Forest::new(3 * tris.len());
        let mut pieces = Forest::new(tris.len());
        let (mut manifold, mut cut) = (Vec::new(), Vec::new());
        for run in uses.chunk_by(|x, y| (x.0, x.1) == (y.0, y.1)) {
            if let [(a, b, s), (_, _, t)] = *run {
                for v in [a, b] {
                    fans.join(corner(s, v), corner(t, v));
                }
                pieces.join(s as usize, t as usize);
                manifold.push(s);
            } else {
                cut.extend_from_slice(run);
            }
        }
        // The cut edges link the fans at their ends into the boundary loops.
        let mut loops = Forest::new(3 * tris.len());
        for &(a, b, t) in &cut {
            loops.join(fans.root(corner(t, a)), fans.root(corner(t, b)));
        }
        // V - E + F and the boundary loops of each piece, kept at its root triangle.
        let (mut chi, mut boundary) = (vec![0i64; tris.len()], vec![0i64; tris.len()]);
        for t in 0..tris.len() {
            let piece = pieces.root(t);
            chi[piece] += 1;
            chi[piece] += (3 * t..3 * t + 3).filter(|&c| fans.root(c) == c).count() as i64;
        }
        for t in manifold {
            chi[pieces.root(t as usize)] -= 1;
        }
        let mut counted = vec![false; 3 * tris.len()];
        for &(a, _, t) in &cut {
            let piece = pieces.root(t as usize);
            chi[piece] -= 1;
            let ring = loops.root(fans.root(corner(t, a)));
            if !std::mem::replace(&mut counted[ring], true) {
                boundary[piece] += 1;
            }
        }
        let genus = (0..tris.len())
            .filter(|&t| pieces.root(t) == t)
            .map(|t| ((2 - chi[t] - boundary[t]).max(0) / 2) as usize)
            .sum();
        Some(genus)
    }
}

/// Disjoint sets over `0..n`, each named by its smallest member (the genus's fans, pieces and
/// loops).
struct Forest(Vec<usize>);

impl Forest {
    fn new(n: usize) -> Forest {
        Forest((0..n).collect())
    }

    fn root(&mut self, mut x: usize) -> usize {
        while self.0[x] != x {
            self.0[x] = self.0[self.0[x]];
            x = self.0[x];
        }
        x
    }

    fn join(&mut self, a: usize, b: usize) {
        let (a, b) = (self.root(a), self.root(b));
        self.0[a.max(b)] = a.min(b);
    }
}

/// Length of the diagonal of the axis-aligned bounding box of the mesh's vertices, in model units.
pub(crate) fn aabb_diagonal(mesh: &Mesh) -> f64 {
    let [lo, hi] = mesh.bounds();
    (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::cuboid;

    #[test]
    fn edge_uses_count_each_edge_both_ways_in_edge_order() {
        // Two triangles on edge (1, 2), one of them the wrong way round, and a degenerate one.
        let mesh = Mesh::new(vec![[0.0; 3]; 4], vec![[0, 1, 2], [3, 1, 2], [3, 3, 0]]).unwrap();
        assert_eq!(
            mesh.edge_uses(),
            [
                ((0, 1), [1, 0]),
                ((0, 2), [0, 1]),
                ((0, 3), [1, 1]),
                ((1, 2), [2, 0]),
                ((1, 3), [0, 1]),
                ((2, 3), [1, 0]),
                ((3, 3), [1, 0]),
            ]
        );
        // A closed outward box: every edge once each way.
        let uses = cuboid([0.0; 3], [1.0; 3]).edge_uses();
        assert_eq!(uses.len(), 18);
        assert!(uses.iter().all(|(_, u)| *u == [1, 1]));
    }

    #[test]
    fn components_are_named_by_their_smallest_vertex() {
        // Triangles (3, 1, 4) and (0, 2, 5); vertex 6 is used by none.
        let mesh = Mesh::new(vec![[0.0; 3]; 7], vec![[3, 1, 4], [0, 2, 5]]).unwrap();
        assert_eq!(mesh.vertex_components(), [0, 1, 0, 1, 1, 0, 6]);
    }

    /// A torus of `n` x `n` quads (two triangles each), outward, `shift` along x.
    fn torus(n: u32, shift: f64) -> Mesh {
        let at = |i: u32, j: u32| (i % n) * n + j % n;
        let tau = std::f64::consts::TAU;
        let positions = (0..n * n)
            .map(|v| {
                let (u, w) = (
                    tau * (v / n) as f64 / n as f64,
                    tau * (v % n) as f64 / n as f64,
                );
                let r = 2.0 + w.cos();
                [shift + r * u.cos(), r * u.sin(), w.sin()]
            })
            .collect();
        let triangles = (0..n)
            .flat_map(|i| {
                (0..n).flat_map(move |j| {
                    [
                        [at(i, j), at(i + 1, j), at(i + 1, j + 1)],
                        [at(i, j), at(i + 1, j + 1), at(i, j + 1)],
                    ]
                })
            })
            .collect();
        Mesh::new(positions, triangles).unwrap()
    }

    /// Both meshes in one, the second's indices after the first's.
    fn both(a: &Mesh, b: &Mesh) -> Mesh {
        let base = a.positions().len() as u32;
        let mut positions = a.positions().to_vec();
        positions.extend_from_slice(b.positions());
        let mut triangles = a.triangles().to_vec();
        triangles.extend(b.triangles().iter().map(|t| t.map(|i| i + base)));
        Mesh::new(positions, triangles).unwrap()
    }

    #[test]
    fn genus_counts_handles_not_holes_pinches_or_fins() {
        let cube = cuboid([0.0; 3], [1.0; 3]);
        assert_eq!(cube.genus(), Some(0));
        assert_eq!(torus(6, 0.0).genus(), Some(1));
        // Two tori apart: the handles add up.
        assert_eq!(both(&torus(6, 0.0), &torus(5, 10.0)).genus(), Some(2));
        // A torus with one quad cut away: open, one boundary loop, still one handle.
        let t = torus(6, 0.0);
        let open = Mesh::new(t.positions().to_vec(), t.triangles()[2..].to_vec()).unwrap();
        assert_eq!(open.genus(), Some(1));
        // A cube with a face missing is a disk: no handle.
        let lid = Mesh::new(cube.positions().to_vec(), cube.triangles()[2..].to_vec()).unwrap();
        assert_eq!(lid.genus(), Some(0));
        // Two cubes sharing one corner (a pinch, V - E + F = 3) and a cube with a fin on an
        // edge (three triangles on that edge): no handle.
        let corner = cuboid([1.0; 3], [2.0; 3]);
        let pinched = both(&cube, &corner);
        let welded: Vec<[u32; 3]> = pinched
            .triangles()
            .iter()
            .map(|t| t.map(|i| if i == 8 { 7 } else { i }))
            .collect();
        let pinched = Mesh::new(pinched.positions().to_vec(), welded).unwrap();
        assert_eq!(pinched.genus(), Some(0));
        let mut positions = cube.positions().to_vec();
        positions.push([0.5, -1.0, 0.0]);
        let mut triangles = cube.triangles().to_vec();
        triangles.push([0, 1, 8]);
        assert_eq!(Mesh::new(positions, triangles).unwrap().genus(), Some(0));
        // A point cloud has no surface.
        let cloud = Mesh::new(vec![[0.0; 3]], vec![]).unwrap();
        assert_eq!(cloud.genus(), None);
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
