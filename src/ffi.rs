//! The one bridge to C++ (CGAL): flat arrays in, flat arrays out, every call fallible.

#[cxx::bridge(namespace = "obbcage")]
pub(crate) mod bridge {
    /// A triangulated surface returned by the exact union.
    struct ShellMesh {
        /// `3 * n_vertices` coordinates, rounded from exact values once.
        positions: Vec<f64>,
        /// `3 * n_triangles` vertex indices, oriented outward.
        triangles: Vec<u32>,
        /// For each triangle, the index of the solid volume (connected solid part) it bounds.
        triangle_volume: Vec<u32>,
        /// For each vertex, the input solid (boxes first, then polyhedra) of which it is a corner,
        /// or -1 for a vertex made by the union where faces of different solids cross.
        vertex_corner_of: Vec<i32>,
        /// Number of solid (marked) volumes in the union.
        solid_volumes: usize,
        /// Number of inner voids whose walls were dropped.
        voids_dropped: usize,
    }

    /// What the exact-predicate checks found.
    struct CageCheck {
        /// Pairs of non-adjacent cage triangles that intersect.
        self_intersecting_pairs: usize,
        /// Pairs (cage triangle, model triangle or degenerate-triangle segment) that meet.
        cage_model_pairs: usize,
        /// Positions in `probe_vertices` of the probes that are not strictly inside the cage.
        outside_probes: Vec<u32>,
        /// For each cage vertex, its distance to the model surface.
        vertex_distances: Vec<f64>,
    }

    /// Thresholds of the mesh improvement (paper 2.5); Rust holds the defaults.
    struct ImproveParams {
        /// A triangle with an angle above this (degrees) is a cap.
        cap_angle_deg: f64,
        /// A triangle whose shortest edge is below this fraction of its longest is a needle.
        needle_ratio: f64,
        /// Vertices with more incident edges than this get edge flips.
        max_valence: u32,
        /// Only angles below this (degrees) at high-valence vertices are flipped away.
        flip_angle_deg: f64,
        /// Sweeps over the mesh per operation.
        passes: u32,
        /// Edges shorter than this (model units) are collapsed, shortest first; 0: none.
        short_edge_length: f64,
        /// Collapse the shortest edges, guarded, until at most this many vertices; 0: no budget.
        max_vertices: u32,
        /// Refine where the cage is farthest from the model until at least this many vertices;
        /// 0: none.
        min_vertices: u32,
        /// Move vertices to where the cage is loosest: split there, collapse elsewhere.
        rebalance: bool,
        /// Move far vertices toward the model, never nearer than `tighten_gap_length`.
        tighten: bool,
        tighten_gap_length: f64,
    }

    /// The improved cage and what was done to it.
    struct ImprovedCage {
        positions: Vec<f64>,
        triangles: Vec<u32>,
        /// Per vertex, as `ShellMesh::vertex_corner_of` (-1 for vertices the improvement made).
        vertex_corner_of: Vec<i32>,
        splits: usize,
        collapses: usize,
        flips: usize,
        /// Vertices moved toward the model (tightening).
        moves: usize,
        /// Operations the guard undid.
        refused_splits: usize,
        refused_collapses: usize,
        refused_flips: usize,
        refused_moves: usize,
    }

    /// The alpha wrap of a model, as flat arrays.
    struct WrapMesh {
        /// `3 * n_vertices` coordinates.
        positions: Vec<f64>,
        /// `3 * n_triangles` vertex indices, oriented outward.
        triangles: Vec<u32>,
    }

    unsafe extern "C++" {
        include!("obbcage/cpp/bridge.h");

        /// Unites boxes and closed polyhedra exactly. `boxes`: 15 numbers per box (3 axes, then
        /// lo[3], then hi[3]). Polyhedron `k` has `sizes[2k]` points (in `points`, 12 numbers
        /// each: 3 axes a0, a1, a2 and coordinates t0, t1, t2, the point being sum t_i a_i,
        /// evaluated exactly) and `sizes[2k + 1]` outward triangles (3 local indices each, in
        /// `triangles`).
        fn union_solids(
            boxes: &[f64],
            points: &[f64],
            triangles: &[u32],
            sizes: &[u32],
        ) -> Result<ShellMesh>;

        #[allow(clippy::too_many_arguments)]
        fn improve_cage(
            cage_positions: &[f64],
            cage_triangles: &[u32],
            vertex_corner_of: &[i32],
            model_positions: &[f64],
            model_triangles: &[u32],
            probe_vertices: &[u32],
            params: &ImproveParams,
        ) -> Result<ImprovedCage>;

        fn check_cage(
            cage_positions: &[f64],
            cage_triangles: &[u32],
            model_positions: &[f64],
            model_triangles: &[u32],
            probe_vertices: &[u32],
        ) -> Result<CageCheck>;

        /// CGAL's `alpha_wrap_3` of the triangle soup; `alpha` and `offset` are absolute lengths,
        /// finite and positive (checked in Rust: CGAL's own checks are compiled out).
        fn alpha_wrap(
            positions: &[f64],
            triangles: &[u32],
            alpha: f64,
            offset: f64,
        ) -> Result<WrapMesh>;

        /// Distance from each point (3 numbers each) to the surface's triangles.
        fn distances_to_surface(
            surface_positions: &[f64],
            surface_triangles: &[u32],
            points: &[f64],
        ) -> Result<Vec<f64>>;
    }
}
