// Exact-predicate checks of a cage against its model: self-intersection, cage-model contact,
// probe vertices strictly inside, and cage-vertex distances to the model surface.
//
// Predicates are exact (Epick: filtered, exact on doubles), so a reported zero is a proof for
// the rounded cage as written, not an estimate.

#include "obbcage/cpp/cgal.h"  // first: see there
#include "obbcage/cpp/bridge.h"
#include "obbcage/cpp/model.h"
#include "obbcage/src/ffi.rs.h"

#include <CGAL/Cartesian_converter.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/intersections.h>

#include <algorithm>

namespace obbcage {

using SurfaceMesh = CGAL::Surface_mesh<Point>;

namespace {

using Exact = CGAL::Exact_predicates_exact_constructions_kernel;

// The largest distance between two of `points`: how far an intersection reaches.
double extent(const std::vector<Exact::Point_3>& points) {
  double d2 = 0;
  for (std::size_t i = 0; i < points.size(); ++i)
    for (std::size_t j = i + 1; j < points.size(); ++j)
      d2 = std::max(d2, CGAL::to_double(CGAL::squared_distance(points[i], points[j])));
  return std::sqrt(d2);
}

// How far the intersection of two triangles reaches (0 for a single point). Constructed in the
// exact kernel: in doubles, the intersection of two coplanar triangles of a folded cage could
// hold NaN points, which the exact fallback of the next predicate cannot convert (GMP raised
// SIGFPE); rounded at the end, which is enough for a figure that only ranks the pairs.
double intersection_extent(const Triangle& a, const Triangle& b) {
  const CGAL::Cartesian_converter<Kernel, Exact> exact;
  const auto meet = CGAL::intersection(exact(a), exact(b));
  if (!meet) return 0;
  std::vector<Exact::Point_3> points;
  if (const auto* s = boost::get<Exact::Segment_3>(&*meet)) {
    points = {s->source(), s->target()};
  } else if (const auto* t = boost::get<Exact::Triangle_3>(&*meet)) {
    points = {t->vertex(0), t->vertex(1), t->vertex(2)};
  } else if (const auto* polygon = boost::get<std::vector<Exact::Point_3>>(&*meet)) {
    points = *polygon;
  }
  return extent(points);
}

}  // namespace

Model::Model(std::unique_ptr<ModelSurface> surface) : surface_(std::move(surface)) {}
Model::~Model() = default;

std::unique_ptr<Model> model_surface(rust::Slice<const double> positions, rust::Slice<const uint32_t> triangles,
                                     rust::Slice<const uint32_t> probe_vertices, bool in_parallel) {
  auto surface = std::make_unique<ModelSurface>(positions, triangles, in_parallel);
  surface->set_probes(probe_vertices);
  return std::make_unique<Model>(std::move(surface));
}

rust::Vec<uint8_t> model_meets_both_ways(const Model& model, rust::Slice<const double> triangles, double clearance) {
  if (triangles.size() % 9 != 0) throw std::invalid_argument("model_meets_both_ways: expected 9 numbers per triangle");
  rust::Vec<uint8_t> out;
  for (std::size_t i = 0; i < triangles.size(); i += 9) {
    const Triangle t(point_at(triangles, static_cast<std::uint32_t>(i / 3)),
                     point_at(triangles, static_cast<std::uint32_t>(i / 3 + 1)),
                     point_at(triangles, static_cast<std::uint32_t>(i / 3 + 2)));
    out.push_back(static_cast<uint8_t>((model.surface().meets(t, clearance) ? 1 : 0) |
                                       (model.surface().meets_exhaustively(t, clearance) ? 2 : 0)));
  }
  return out;
}

rust::Vec<uint8_t> model_nearer_both_ways(const Model& model, rust::Slice<const double> points, double radius) {
  if (points.size() % 3 != 0) throw std::invalid_argument("model_nearer_both_ways: expected 3 numbers per point");
  rust::Vec<uint8_t> out;
  for (std::size_t i = 0; i < points.size(); i += 3) {
    const Point p = point_at(points, static_cast<std::uint32_t>(i / 3));
    out.push_back(static_cast<uint8_t>((model.surface().nearer_than(p, radius) ? 1 : 0) |
                                       (model.surface().distance(p) < radius ? 2 : 0)));
  }
  return out;
}

CageCheck check_cage(rust::Slice<const double> cage_positions, rust::Slice<const uint32_t> cage_triangles,
                     const Model& surface, bool every_vertex) {
  const std::size_t n_cage = cage_positions.size() / 3;
  SurfaceMesh cage;
  read_flat_mesh(
      cage_positions, cage_triangles, "check: cage", [&](const Point& p) { cage.add_vertex(p); },
      [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) {
        return cage.add_face(SurfaceMesh::Vertex_index(a), SurfaceMesh::Vertex_index(b), SurfaceMesh::Vertex_index(c)) !=
               SurfaceMesh::null_face();
      });

  CageCheck out;
  std::vector<std::pair<SurfaceMesh::Face_index, SurfaceMesh::Face_index>> pairs;
  CGAL::Polygon_mesh_processing::self_intersections(cage, std::back_inserter(pairs));
  out.self_intersecting_pairs = pairs.size();
  // The worst pair: the one whose intersection reaches farthest (the lowest indices on a tie).
  out.worst_self_extent = -1;
  const auto triangle = [&](SurfaceMesh::Face_index f) {
    auto h = cage.halfedge(f);
    return Triangle(cage.point(cage.source(h)), cage.point(cage.target(h)), cage.point(cage.target(cage.next(h))));
  };
  for (const auto& [f, g] : pairs) {
    const double e = intersection_extent(triangle(f), triangle(g));
    const std::uint32_t a = std::min(std::uint32_t(f), std::uint32_t(g)), b = std::max(std::uint32_t(f), std::uint32_t(g));
    const auto& w = out.worst_self_pair;
    if (w.empty() || e > out.worst_self_extent ||
        (e == out.worst_self_extent && (a < w[0] || (a == w[0] && b < w[1])))) {
      out.worst_self_pair.clear();
      out.worst_self_pair.push_back(a);
      out.worst_self_pair.push_back(b);
      out.worst_self_extent = e;
    }
  }

  const ModelSurface& model = surface.surface();
  out.cage_model_pairs = 0;
  for (auto f : cage.faces()) out.cage_model_pairs += model.count_meeting(triangle(f));

  CGAL::Side_of_triangle_mesh<SurfaceMesh, Kernel> inside(cage);
  const std::vector<Point>& probes = every_vertex ? model.points() : model.probes();
  for (std::size_t i = 0; i < probes.size(); ++i) {
    if (inside(probes[i]) != CGAL::ON_BOUNDED_SIDE) out.outside_probes.push_back(static_cast<std::uint32_t>(i));
  }

  out.vertex_distances.reserve(n_cage);
  for (auto v : cage.vertices()) out.vertex_distances.push_back(model.distance(cage.point(v)));
  return out;
}

// Point-to-surface distances for the sampled Hausdorff distance (src/distance.rs).
rust::Vec<double> distances_to_surface(rust::Slice<const double> surface_positions,
                                       rust::Slice<const uint32_t> surface_triangles,
                                       rust::Slice<const double> points) {
  const ModelSurface surface(surface_positions, surface_triangles);
  rust::Vec<double> out;
  out.reserve(points.size() / 3);
  for (std::size_t i = 0; i + 2 < points.size(); i += 3)
    out.push_back(surface.distance(Point(points[i], points[i + 1], points[i + 2])));
  return out;
}

}  // namespace obbcage
