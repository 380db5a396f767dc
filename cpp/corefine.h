// CGAL's corefinement union as a second union to compare ours with (cpp/corefine.cpp), behind
// its own bridge (src/corefine/ffi.rs): compiled only with the `baselines` feature (build.rs).
#pragma once

#include "rust/cxx.h"

#include <cstdint>

namespace obbcage {

struct CorefinedMesh;

// The union of closed triangle meshes (`sizes` holds, per solid, its point count and its
// triangle count; `points` 12 doubles per point, 3 axes a0, a1, a2 and 3 coordinates t along
// them, the point being sum t_k a_k computed exactly, as in union_solids; `triangles` 3 indices
// into the solid's own points each, solid after solid), by CGAL's corefinement on exact
// constructions, united pairwise in a balanced tree, rounded to double once at the end. Throws
// when a solid is not a closed 2-manifold or a union is not a 2-manifold (CGAL then refuses it).
CorefinedMesh corefine_union(rust::Slice<const double> points, rust::Slice<const std::uint32_t> triangles,
                             rust::Slice<const std::uint32_t> sizes);

}  // namespace obbcage
