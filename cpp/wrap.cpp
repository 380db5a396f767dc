// Alpha wrapping (CGAL's 3D Alpha Wrapping, Portaneri et al. 2022) as a baseline to compare our
// cages with, and point-to-surface distances for the sampled Hausdorff distance.
//
// Both live in this one translation unit: a CGAL file costs about a minute and 2 GB to compile.
// Rust validates alpha and offset before calling (NDEBUG is defined, CGAL checks nothing).

#include "obbcage/cpp/bridge.h"
#include "obbcage/cpp/model.h"
#include "obbcage/src/ffi.rs.h"

#include <CGAL/Surface_mesh.h>
#include <CGAL/alpha_wrap_3.h>

#include <array>
#include <vector>

namespace obbcage {

WrapMesh alpha_wrap(rust::Slice<const double> positions, rust::Slice<const uint32_t> triangles, double alpha,
                    double offset) {
  const std::size_t n = positions.size() / 3;
  std::vector<Point> points;
  points.reserve(n);
  for (std::size_t i = 0; i < n; ++i) points.push_back(point_at(positions, i));
  std::vector<std::array<std::size_t, 3>> faces;
  faces.reserve(triangles.size() / 3);
  for (std::size_t t = 0; t + 2 < triangles.size(); t += 3) {
    for (int k = 0; k < 3; ++k)
      if (triangles[t + k] >= n) throw std::invalid_argument("alpha wrap: model index out of range");
    faces.push_back({triangles[t], triangles[t + 1], triangles[t + 2]});
  }

  CGAL::Surface_mesh<Point> wrap;
  CGAL::alpha_wrap_3(points, faces, alpha, offset, wrap);
  if (wrap.has_garbage()) wrap.collect_garbage();

  WrapMesh out;
  out.positions.reserve(3 * wrap.number_of_vertices());
  for (auto v : wrap.vertices()) {
    const Point& p = wrap.point(v);
    out.positions.push_back(p.x());
    out.positions.push_back(p.y());
    out.positions.push_back(p.z());
  }
  out.triangles.reserve(3 * wrap.number_of_faces());
  for (auto f : wrap.faces()) {
    int corners = 0;
    for (auto v : CGAL::vertices_around_face(wrap.halfedge(f), wrap)) {
      out.triangles.push_back(static_cast<std::uint32_t>(v.idx()));
      ++corners;
    }
    if (corners != 3) throw std::runtime_error("alpha wrap: output face is not a triangle");
  }
  return out;
}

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
