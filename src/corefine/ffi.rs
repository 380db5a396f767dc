//! The corefinement union's bridge to C++ (cpp/corefine.cpp), apart from the main one
//! (src/ffi.rs) so that build.rs compiles it, and CGAL's corefinement, only with the
//! `baselines` feature.

#[cxx::bridge(namespace = "obbcage")]
pub(crate) mod bridge {
    /// The union's surface, as flat arrays, rounded to double once at the end.
    struct CorefinedMesh {
        /// `3 * n_vertices` coordinates.
        positions: Vec<f64>,
        /// `3 * n_triangles` vertex indices, oriented outward (inward on an inner void's walls).
        triangles: Vec<u32>,
    }

    unsafe extern "C++" {
        include!("obbcage/cpp/corefine.h");

        /// The union of closed triangle meshes by CGAL's `corefine_and_compute_union` on exact
        /// constructions: `sizes` holds, per solid, its point and triangle counts; each point is
        /// 12 numbers, 3 axes and its 3 coordinates along them (evaluated exactly); each solid's
        /// triangles index its own points. Errs when a solid or a union is not a closed
        /// 2-manifold.
        fn corefine_union(
            points: &[f64],
            triangles: &[u32],
            sizes: &[u32],
        ) -> Result<CorefinedMesh>;
    }
}
