// The model surface as the checks see it: its triangles in an AABB tree, with degenerate
// triangles kept apart as segments, all under exact predicates (Epick: filtered, exact on
// doubles). Shared by the verification and the guards of the mesh improvement.
#pragma once

#include "rust/cxx.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <cmath>
#include <stdexcept>
#include <vector>

namespace obbcage {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Triangle = Kernel::Triangle_3;
using Segment = Kernel::Segment_3;

inline Point point_at(rust::Slice<const double> xyz, std::uint32_t i) {
  return Point(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
}

class ModelSurface {
 public:
  ModelSurface(rust::Slice<const double> positions, rust::Slice<const uint32_t> triangles) {
    const std::size_t n = positions.size() / 3;
    for (std::size_t t = 0; t + 2 < triangles.size(); t += 3) {
      for (int k = 0; k < 3; ++k)
        if (triangles[t + k] >= n) throw std::invalid_argument("model index out of range");
      const Point a = point_at(positions, triangles[t]), b = point_at(positions, triangles[t + 1]),
                  c = point_at(positions, triangles[t + 2]);
      if (CGAL::collinear(a, b, c)) {
        slivers_.push_back(farthest_pair(a, b, c));
      } else {
        triangles_.emplace_back(a, b, c);
      }
    }
    tree_.insert(triangles_.begin(), triangles_.end());
    tree_.build();
    if (!triangles_.empty()) tree_.accelerate_distance_queries();
  }

  // Number of model triangles (and degenerate-triangle segments) that `t` meets, touching included.
  std::size_t count_meeting(const Triangle& t) const {
    std::size_t n = triangles_.empty() ? 0 : tree_.number_of_intersected_primitives(t);
    for (const Segment& s : slivers_)
      if (CGAL::do_overlap(t.bbox(), s.bbox()) && CGAL::do_intersect(t, s)) ++n;
    return n;
  }

  bool meets(const Triangle& t) const {
    if (!triangles_.empty() && tree_.do_intersect(t)) return true;
    for (const Segment& s : slivers_)
      if (CGAL::do_overlap(t.bbox(), s.bbox()) && CGAL::do_intersect(t, s)) return true;
    return false;
  }

  // The nearest point of the model's (non-degenerate) triangles; `p` itself if there are none.
  Point closest(const Point& p) const { return triangles_.empty() ? p : tree_.closest_point(p); }

  double distance(const Point& p) const {
    double d2 = triangles_.empty() ? INFINITY : tree_.squared_distance(p);
    for (const Segment& s : slivers_) d2 = std::min(d2, CGAL::squared_distance(p, s));
    return std::sqrt(d2);
  }

 private:
  using TriangleList = std::vector<Triangle>;
  using Primitive = CGAL::AABB_triangle_primitive<Kernel, TriangleList::const_iterator>;
  using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;

  // A degenerate triangle is the segment between its two farthest corners.
  static Segment farthest_pair(const Point& a, const Point& b, const Point& c) {
    const double ab = CGAL::squared_distance(a, b), bc = CGAL::squared_distance(b, c),
                 ca = CGAL::squared_distance(c, a);
    if (ab >= bc && ab >= ca) return Segment(a, b);
    if (bc >= ca) return Segment(b, c);
    return Segment(c, a);
  }

  TriangleList triangles_;
  std::vector<Segment> slivers_;
  Tree tree_;
};

}  // namespace obbcage
