// Exact-predicate checks of a cage against its model: self-intersection, cage-model contact,
// probe vertices strictly inside, and cage-vertex distances to the model surface.
//
// Predicates are exact (Epick: filtered, exact on doubles), so a reported zero is a proof for
// the rounded cage as written, not an estimate.

#include "obbcage/cpp/bridge.h"
#include "obbcage/src/ffi.rs.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>

#include <cmath>
#include <stdexcept>
#include <vector>

namespace obbcage {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Triangle = Kernel::Triangle_3;
using Segment = Kernel::Segment_3;
using Mesh = CGAL::Surface_mesh<Point>;
using TriangleList = std::vector<Triangle>;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, TriangleList::const_iterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;

Point point_at(rust::Slice<const double> xyz, std::uint32_t i) {
  return Point(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
}

// A degenerate triangle is the segment between its two farthest corners.
Segment as_segment(const Point& a, const Point& b, const Point& c) {
  const double ab = CGAL::squared_distance(a, b), bc = CGAL::squared_distance(b, c),
               ca = CGAL::squared_distance(c, a);
  if (ab >= bc && ab >= ca) return Segment(a, b);
  if (bc >= ca) return Segment(b, c);
  return Segment(c, a);
}

}  // namespace

CageCheck check_cage(rust::Slice<const double> cage_positions, rust::Slice<const uint32_t> cage_triangles,
                     rust::Slice<const double> model_positions, rust::Slice<const uint32_t> model_triangles,
                     rust::Slice<const uint32_t> probe_vertices) {
  const std::size_t n_cage = cage_positions.size() / 3, n_model = model_positions.size() / 3;
  Mesh cage;
  for (std::size_t i = 0; i < n_cage; ++i) cage.add_vertex(point_at(cage_positions, i));
  for (std::size_t t = 0; t + 2 < cage_triangles.size(); t += 3) {
    for (int k = 0; k < 3; ++k)
      if (cage_triangles[t + k] >= n_cage) throw std::invalid_argument("check: cage index out of range");
    auto f = cage.add_face(Mesh::Vertex_index(cage_triangles[t]), Mesh::Vertex_index(cage_triangles[t + 1]),
                           Mesh::Vertex_index(cage_triangles[t + 2]));
    if (f == Mesh::null_face()) throw std::invalid_argument("check: cage is not an oriented 2-manifold");
  }

  CageCheck out;
  std::vector<std::pair<Mesh::Face_index, Mesh::Face_index>> pairs;
  CGAL::Polygon_mesh_processing::self_intersections(cage, std::back_inserter(pairs));
  out.self_intersecting_pairs = pairs.size();

  TriangleList model;
  std::vector<Segment> slivers;
  for (std::size_t t = 0; t + 2 < model_triangles.size(); t += 3) {
    for (int k = 0; k < 3; ++k)
      if (model_triangles[t + k] >= n_model) throw std::invalid_argument("check: model index out of range");
    const Point a = point_at(model_positions, model_triangles[t]), b = point_at(model_positions, model_triangles[t + 1]),
                c = point_at(model_positions, model_triangles[t + 2]);
    if (CGAL::collinear(a, b, c)) {
      slivers.push_back(as_segment(a, b, c));
    } else {
      model.emplace_back(a, b, c);
    }
  }
  Tree tree(model.begin(), model.end());
  tree.accelerate_distance_queries();

  out.cage_model_pairs = 0;
  for (auto f : cage.faces()) {
    auto h = cage.halfedge(f);
    const Triangle tri(cage.point(cage.source(h)), cage.point(cage.target(h)),
                       cage.point(cage.target(cage.next(h))));
    if (!model.empty()) out.cage_model_pairs += tree.number_of_intersected_primitives(tri);
    for (const Segment& s : slivers)
      if (CGAL::do_overlap(tri.bbox(), s.bbox()) && CGAL::do_intersect(tri, s)) ++out.cage_model_pairs;
  }

  CGAL::Side_of_triangle_mesh<Mesh, Kernel> inside(cage);
  for (std::size_t i = 0; i < probe_vertices.size(); ++i) {
    const std::uint32_t v = probe_vertices[i];
    if (v >= n_model) throw std::invalid_argument("check: probe index out of range");
    if (inside(point_at(model_positions, v)) != CGAL::ON_BOUNDED_SIDE)
      out.outside_probes.push_back(static_cast<std::uint32_t>(i));
  }

  out.vertex_distances.reserve(n_cage);
  for (auto v : cage.vertices()) {
    double d2 = model.empty() ? INFINITY : tree.squared_distance(cage.point(v));
    for (const Segment& s : slivers) d2 = std::min(d2, CGAL::squared_distance(cage.point(v), s));
    out.vertex_distances.push_back(std::sqrt(d2));
  }
  return out;
}

}  // namespace obbcage
