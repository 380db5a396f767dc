//! The alpha wrap's bridge to C++ (cpp/wrap.cpp), apart from the main one (src/ffi.rs) so that
//! build.rs compiles it, and CGAL's alpha wrap, only with the `baselines` feature.

#[cxx::bridge(namespace = "obbcage")]
pub(crate) mod bridge {
    /// The alpha wrap of a model, as flat arrays.
    struct WrapMesh {
        /// `3 * n_vertices` coordinates.
        positions: Vec<f64>,
        /// `3 * n_triangles` vertex indices, oriented outward.
        triangles: Vec<u32>,
    }

    unsafe extern "C++" {
        include!("obbcage/cpp/bridge.h");

        /// CGAL's `alpha_wrap_3` of the triangle soup; `alpha` and `offset` are absolute lengths,
        /// finite and positive (checked in Rust: CGAL's own checks are compiled out).
        fn alpha_wrap(
            positions: &[f64],
            triangles: &[u32],
            alpha: f64,
            offset: f64,
        ) -> Result<WrapMesh>;
    }
}
