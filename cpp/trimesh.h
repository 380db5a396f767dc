// The cage as OpenMesh holds it for the improvement, in double precision, and the measures of
// its triangles: the classification of 2.5 (caps, needles, valence) the operations act on and
// Rust reports, and the angles the shrink flow keeps.
#pragma once

#include "obbcage/cpp/cgal.h"  // first: see there
#include "obbcage/cpp/model.h"
#include "obbcage/src/ffi.rs.h"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <CGAL/Surface_mesh.h>

#include <algorithm>
#include <array>
#include <cmath>

namespace obbcage {

struct Traits : OpenMesh::DefaultTraits {
  using Point = OpenMesh::Vec3d;
  using Normal = OpenMesh::Vec3d;
  VertexAttributes(OpenMesh::Attributes::Status);
  EdgeAttributes(OpenMesh::Attributes::Status);
  HalfedgeAttributes(OpenMesh::Attributes::Status | OpenMesh::Attributes::PrevHalfedge);
  FaceAttributes(OpenMesh::Attributes::Status);
};
using TriMesh = OpenMesh::TriMesh_ArrayKernelT<Traits>;
using VH = TriMesh::VertexHandle;
using SurfaceMesh = CGAL::Surface_mesh<Point>;

inline Point to_cgal(const OpenMesh::Vec3d& p) { return Point(p[0], p[1], p[2]); }

// Angle at corner `a` of triangle (a, b, c), in radians.
inline double corner_angle(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c) {
  const OpenMesh::Vec3d u = b - a, v = c - a;
  return std::atan2(OpenMesh::cross(u, v).norm(), OpenMesh::dot(u, v));
}

inline std::array<VH, 3> corners(const TriMesh& m, TriMesh::FaceHandle f) {
  auto h = m.halfedge_handle(f);
  return {m.from_vertex_handle(h), m.to_vertex_handle(h), m.to_vertex_handle(m.next_halfedge_handle(h))};
}

inline double min_angle(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c) {
  return std::min({corner_angle(a, b, c), corner_angle(b, c, a), corner_angle(c, a, b)});
}

// `at(x, y, z)` for the corner x of triangle (a, b, c) with the smallest angle, the one opposite
// the shortest edge, and the other two in turn.
template <class At>
auto at_smallest_corner(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c, At&& at) {
  const double ab = (b - a).sqrnorm(), bc = (c - b).sqrnorm(), ca = (a - c).sqrnorm();
  if (bc <= ab && bc <= ca) return at(a, b, c);
  return ca <= ab ? at(b, c, a) : at(c, a, b);
}

// The smallest angle of triangle (a, b, c), in radians.
inline double smallest_angle(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c) {
  return at_smallest_corner(a, b, c, corner_angle);
}

// The smallest angle (radians) of the four triangles that a split of edge (a, b) of triangles
// (a, b, c) and (b, a, d) at `mid` makes.
inline double smallest_angle_after_split(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c,
                                  const OpenMesh::Vec3d& d, const OpenMesh::Vec3d& mid) {
  return std::min({smallest_angle(a, mid, c), smallest_angle(mid, b, c), smallest_angle(b, mid, d), smallest_angle(mid, a, d)});
}

// An angle (radians) to compare corner angles with, and its cosine.
struct AngleBound {
  explicit AngleBound(double radians) : angle(radians), cosine(std::cos(radians)) {}
  double angle, cosine;
};

// The sign of `corner_angle(a, b, c) - bound.angle` (a bound in [0, pi]; coordinates far from
// overflow when squared twice), as those doubles compare: by the cosine where that decides by
// far more than the rounding error of either (both are within a few units in the last place of
// the true angle, and a cosine moves no faster than its angle), else by `corner_angle` itself.
// The same answers, mostly without the arc tangent.
inline int compare_corner_angle(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c,
                         const AngleBound& bound) {
  const OpenMesh::Vec3d u = b - a, v = c - a;
  const double sine = OpenMesh::cross(u, v).norm(), dot = OpenMesh::dot(u, v);
  const double size = std::sqrt(sine * sine + dot * dot);
  if (size > 0.0) {
    const double cosine = dot / size;
    if (cosine < bound.cosine - 1e-9) return 1;
    if (cosine > bound.cosine + 1e-9) return -1;
  }
  const double angle = std::atan2(sine, dot);
  return angle > bound.angle ? 1 : angle < bound.angle ? -1 : 0;
}

// The sign of `smallest_angle(a, b, c) - bound.angle`, as `compare_corner_angle` finds it.
inline int compare_smallest_angle(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c,
                           const AngleBound& bound) {
  return at_smallest_corner(a, b, c, [&](const auto& x, const auto& y, const auto& z) {
    return compare_corner_angle(x, y, z, bound);
  });
}

// The classification of 2.5, the one place it is made: the operations act on it, and the
// quality Rust reports (`measure`) counts it.

// The cap angle of `params` in radians: the one conversion from Rust's degrees.
inline double cap_angle(const EditorParams& params) { return params.cap_angle_deg * M_PI / 180.0; }

// The shrink flow's angle rule in radians: the one conversion from Rust's degrees.
inline double quality_angle(const EditorParams& params) { return params.quality_angle_deg * M_PI / 180.0; }

// A triangle whose largest angle (radians) is above the cap angle is a cap.
inline bool is_cap(double largest_angle, double cap_angle) { return largest_angle > cap_angle; }

// The same rule for triangle (a, b, c) itself, without its largest angle: a corner angle above
// `cap`, as `compare_corner_angle` decides for each.
inline bool is_cap_triangle(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c,
                     const AngleBound& cap) {
  return compare_corner_angle(a, b, c, cap) > 0 || compare_corner_angle(b, c, a, cap) > 0 ||
         compare_corner_angle(c, a, b, cap) > 0;
}

// A triangle whose shortest edge is below `ratio` times its longest is a needle.
inline bool is_needle(double shortest, double longest, double ratio) { return shortest < ratio * longest; }

// Triangle quality of `m` by the thresholds of `params`.
inline MeshQuality measure(const TriMesh& m, const EditorParams& params) {
  MeshQuality q{};
  const double cap = cap_angle(params);
  double smallest = M_PI;
  for (auto f : m.faces()) {
    const auto c = corners(m, f);
    const auto &a = m.point(c[0]), &b = m.point(c[1]), &d = m.point(c[2]);
    const double angles[3] = {corner_angle(a, b, d), corner_angle(b, d, a), corner_angle(d, a, b)};
    const double lengths[3] = {(b - a).norm(), (d - b).norm(), (a - d).norm()};
    q.caps += is_cap(std::max({angles[0], angles[1], angles[2]}), cap);
    q.needles += is_needle(std::min({lengths[0], lengths[1], lengths[2]}),
                           std::max({lengths[0], lengths[1], lengths[2]}), params.needle_ratio);
    smallest = std::min({smallest, angles[0], angles[1], angles[2]});
  }
  for (auto v : m.vertices()) {
    ++q.vertices;
    q.high_valence += m.valence(v) > params.max_valence;
    q.max_valence = std::max<std::size_t>(q.max_valence, m.valence(v));
  }
  q.min_angle_deg = smallest * 180.0 / M_PI;
  return q;
}

}  // namespace obbcage
