// Alpha wrapping (CGAL's 3D Alpha Wrapping, Portaneri et al. 2022) as a baseline to compare our
// cages with, behind its own bridge (src/wrap/ffi.rs): compiled only with the `baselines`
// feature (build.rs).
// Rust validates alpha and offset before calling (NDEBUG is defined, CGAL checks nothing).

#include "obbcage/cpp/cgal.h"  // first: see there
#include "obbcage/cpp/bridge.h"
#include "obbcage/cpp/model.h"
#include "obbcage/src/wrap/ffi.rs.h"

#include <CGAL/Surface_mesh.h>
#include <CGAL/alpha_wrap_3.h>

#include <array>
#include <vector>

namespace obbcage {

WrapMesh alpha_wrap(rust::Slice<const double> positions, rust::Slice<const uint32_t> triangles, double alpha,
                    double offset) {
  std::vector<Point> points;
  std::vector<std::array<std::size_t, 3>> faces;
  points.reserve(positions.size() / 3);
  faces.reserve(triangles.size() / 3);
  read_flat_mesh(
      positions, triangles, "alpha wrap: model", [&](const Point& p) { points.push_back(p); },
      [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) {
        faces.push_back({a, b, c});
        return true;
      });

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

}  // namespace obbcage
