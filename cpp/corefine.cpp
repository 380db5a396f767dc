// CGAL's corefinement (Polygon_mesh_processing::corefine_and_compute_union) on Surface_mesh with
// exact constructions: a second union of the solids, to compare the Nef union (cpp/union.cpp)
// with. Only mechanism: Rust (src/corefine.rs) builds the solids' triangles, drops the walls of
// inner voids and finds the corners' solids.

#include "obbcage/cpp/cgal.h"  // first: see there
#include "obbcage/cpp/corefine.h"
#include "obbcage/src/corefine/ffi.rs.h"

#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/corefinement.h>
#include <CGAL/Surface_mesh.h>

#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace obbcage {
namespace {

using Exact = CGAL::Exact_predicates_exact_constructions_kernel;
using ExactMesh = CGAL::Surface_mesh<Exact::Point_3>;
namespace PMP = CGAL::Polygon_mesh_processing;

// Solid `index`, its points from `first_point` and its triangles from `first_triangle`.
ExactMesh solid_mesh(rust::Slice<const double> framed, rust::Slice<const std::uint32_t> triangles,
                     std::size_t first_point, std::size_t points, std::size_t first_triangle,
                     std::size_t faces, std::size_t index) {
  const std::string what = "corefine: solid " + std::to_string(index);
  if (12 * (first_point + points) > framed.size() || 3 * (first_triangle + faces) > triangles.size())
    throw std::runtime_error(what + " runs past the arrays");
  ExactMesh mesh;
  std::vector<ExactMesh::Vertex_index> vertices;
  vertices.reserve(points);
  for (std::size_t i = 0; i < points; ++i) {
    const double* p = &framed[12 * (first_point + i)];
    Exact::Vector_3 sum = CGAL::NULL_VECTOR;
    for (int k = 0; k < 3; ++k)
      sum = sum + Exact::Vector_3(p[3 * k], p[3 * k + 1], p[3 * k + 2]) * Exact::FT(p[9 + k]);
    vertices.push_back(mesh.add_vertex(CGAL::ORIGIN + sum));
  }
  for (std::size_t t = 0; t < faces; ++t) {
    const std::uint32_t* c = &triangles[3 * (first_triangle + t)];
    if (c[0] >= points || c[1] >= points || c[2] >= points)
      throw std::runtime_error(what + ": a triangle index is out of range");
    if (mesh.add_face(vertices[c[0]], vertices[c[1]], vertices[c[2]]) == ExactMesh::null_face())
      throw std::runtime_error(what + " is not an oriented 2-manifold");
  }
  if (!CGAL::is_closed(mesh)) throw std::runtime_error(what + " is not closed");
  return mesh;
}

CorefinedMesh flat(ExactMesh& mesh) {
  if (mesh.has_garbage()) mesh.collect_garbage();
  CorefinedMesh out;
  out.positions.reserve(3 * mesh.number_of_vertices());
  for (auto v : mesh.vertices()) {
    const Exact::Point_3& p = mesh.point(v);
    out.positions.push_back(CGAL::to_double(p.x()));
    out.positions.push_back(CGAL::to_double(p.y()));
    out.positions.push_back(CGAL::to_double(p.z()));
  }
  out.triangles.reserve(3 * mesh.number_of_faces());
  for (auto f : mesh.faces()) {
    int corners = 0;
    for (auto v : CGAL::vertices_around_face(mesh.halfedge(f), mesh)) {
      out.triangles.push_back(static_cast<std::uint32_t>(v.idx()));
      ++corners;
    }
    if (corners != 3) throw std::runtime_error("corefine: an output face is not a triangle");
  }
  return out;
}

}  // namespace

CorefinedMesh corefine_union(rust::Slice<const double> points, rust::Slice<const std::uint32_t> triangles,
                             rust::Slice<const std::uint32_t> sizes) {
  std::vector<ExactMesh> meshes;
  std::size_t point = 0, triangle = 0;
  for (std::size_t s = 0; s + 1 < sizes.size(); s += 2) {
    meshes.push_back(solid_mesh(points, triangles, point, sizes[s], triangle, sizes[s + 1], s / 2));
    point += sizes[s];
    triangle += sizes[s + 1];
  }
  if (meshes.empty()) throw std::runtime_error("corefine: no solids to unite");
  // Pairwise, level by level: each mesh goes through about log2(n) unions, not n.
  while (meshes.size() > 1) {
    std::vector<ExactMesh> next;
    next.reserve((meshes.size() + 1) / 2);
    for (std::size_t i = 0; i + 1 < meshes.size(); i += 2) {
      ExactMesh united;
      if (!PMP::corefine_and_compute_union(meshes[i], meshes[i + 1], united))
        throw std::runtime_error("corefine: the union of two solids' unions is not a 2-manifold");
      next.push_back(std::move(united));
    }
    if (meshes.size() % 2 == 1) next.push_back(std::move(meshes.back()));
    meshes = std::move(next);
  }
  return flat(meshes.front());
}

}  // namespace obbcage
