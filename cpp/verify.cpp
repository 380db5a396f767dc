// Exact-predicate checks of a cage against its model: self-intersection, cage-model contact,
// probe vertices strictly inside, and cage-vertex distances to the model surface.
//
// Predicates are exact (Epick: filtered, exact on doubles), so a reported zero is a proof for
// the rounded cage as written, not an estimate.

#include "obbcage/cpp/bridge.h"
#include "obbcage/cpp/model.h"
#include "obbcage/src/ffi.rs.h"

#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>

namespace obbcage {

using SurfaceMesh = CGAL::Surface_mesh<Point>;

CageCheck check_cage(rust::Slice<const double> cage_positions, rust::Slice<const uint32_t> cage_triangles,
                     rust::Slice<const double> model_positions, rust::Slice<const uint32_t> model_triangles,
                     rust::Slice<const uint32_t> probe_vertices) {
  const std::size_t n_cage = cage_positions.size() / 3, n_model = model_positions.size() / 3;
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

  const ModelSurface model(model_positions, model_triangles);
  out.cage_model_pairs = 0;
  for (auto f : cage.faces()) {
    auto h = cage.halfedge(f);
    out.cage_model_pairs += model.count_meeting(
        Triangle(cage.point(cage.source(h)), cage.point(cage.target(h)), cage.point(cage.target(cage.next(h)))));
  }

  CGAL::Side_of_triangle_mesh<SurfaceMesh, Kernel> inside(cage);
  for (std::size_t i = 0; i < probe_vertices.size(); ++i) {
    const std::uint32_t v = probe_vertices[i];
    if (v >= n_model) throw std::invalid_argument("check: probe index out of range");
    if (inside(point_at(model_positions, v)) != CGAL::ON_BOUNDED_SIDE)
      out.outside_probes.push_back(static_cast<std::uint32_t>(i));
  }

  out.vertex_distances.reserve(n_cage);
  for (auto v : cage.vertices()) out.vertex_distances.push_back(model.distance(cage.point(v)));
  return out;
}

}  // namespace obbcage
