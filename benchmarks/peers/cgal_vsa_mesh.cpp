// CGAL peer for benchmarks/bench_simplify.py: the mesh of CGAL's variational
// shape approximation (Cohen-Steiner, Alliez & Desbrun 2004; L2,1 metric,
// hierarchical seeding, CGAL's default meshing options), written as OFF.
//
//   cgal_vsa_mesh MESH.off OUT.off PROXIES [ITERATIONS=20] [RELAXATIONS=5]
//
// Triangles with a repeated vertex index are left out; the soup is oriented
// as in cgal_segment.cpp. On stdout: one JSON line with the counts and the
// seconds of the CGAL call (no file I/O). Exit 1 when CGAL builds no mesh.

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/IO/OFF.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_approximation/approximate_triangle_mesh.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <vector>

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;
namespace PMP = CGAL::Polygon_mesh_processing;
namespace VSA = CGAL::Surface_mesh_approximation;

int main(int argc, char** argv) {
  if (argc < 4) {
    std::cerr << "usage: cgal_vsa_mesh MESH.off OUT.off PROXIES [ITERATIONS] [RELAXATIONS]\n";
    return 2;
  }
  const std::size_t proxies = std::strtoul(argv[3], nullptr, 10);
  const std::size_t iterations = argc > 4 ? std::strtoul(argv[4], nullptr, 10) : 20;
  const std::size_t relaxations = argc > 5 ? std::strtoul(argv[5], nullptr, 10) : 5;
  std::vector<Point> points;
  std::vector<std::array<std::size_t, 3>> input, soup;
  if (!CGAL::IO::read_OFF(argv[1], points, input) || input.empty()) {
    std::cerr << "cgal_vsa_mesh: cannot read triangles from " << argv[1] << "\n";
    return 1;
  }
  for (const auto& t : input)
    if (t[0] != t[1] && t[1] != t[2] && t[0] != t[2]) soup.push_back(t);
  PMP::orient_polygon_soup(points, soup);
  Mesh mesh;
  PMP::polygon_soup_to_polygon_mesh(points, soup, mesh);

  std::vector<Point> anchors;
  std::vector<std::array<std::size_t, 3>> triangles;
  const auto t0 = std::chrono::steady_clock::now();
  const bool manifold = VSA::approximate_triangle_mesh(
      mesh, CGAL::parameters::seeding_method(VSA::HIERARCHICAL)
                .max_number_of_proxies(proxies)
                .number_of_iterations(iterations)
                .number_of_relaxations(relaxations)
                .anchors(std::back_inserter(anchors))
                .triangles(std::back_inserter(triangles)));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (triangles.empty()) {
    std::cerr << "cgal_vsa_mesh: no output mesh\n";
    return 1;
  }
  std::ofstream out(argv[2]);
  out.precision(17);
  out << "OFF\n" << anchors.size() << ' ' << triangles.size() << " 0\n";
  for (const Point& p : anchors) out << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
  for (const auto& t : triangles) out << "3 " << t[0] << ' ' << t[1] << ' ' << t[2] << '\n';
  if (!out) {
    std::cerr << "cgal_vsa_mesh: cannot write " << argv[2] << "\n";
    return 1;
  }
  std::printf("{\"proxies\": %zu, \"anchors\": %zu, \"triangles\": %zu, \"manifold\": %s, \"seconds\": %.6f}\n",
              proxies, anchors.size(), triangles.size(), manifold ? "true" : "false", seconds);
  return 0;
}
