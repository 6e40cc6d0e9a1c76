// CGAL peers for meshseg's benchmarks: segments a triangle mesh with CGAL's
// variational shape approximation (VSA, L2,1 metric) or with CGAL's region
// growing of least-squares planes, and writes one label per input triangle.
//
//   cgal_segment rg  MESH.off OUT.seg [--max-angle 20] [--max-distance-rel 0.01]
//                                     [--min-region-size 1]
//   cgal_segment vsa MESH.off OUT.seg (--proxies N | --error-drop E)
//                                     [--iterations 20] [--relaxations 5]
//
// Input: an ASCII or binary OFF file of triangles. Output: OUT.seg, one
// integer label per line in input triangle order (the PSB .seg layout).
// Triangles that cannot enter the halfedge mesh (a repeated vertex index)
// and triangles left unassigned by region growing each get a label of their
// own, numbered after the regions. On stdout: one JSON line with the counts
// and two wall times, both excluding file I/O:
//   build_seconds    polygon soup -> oriented CGAL::Surface_mesh
//   segment_seconds  the CGAL segmentation call(s) on that mesh
// --max-distance-rel is a fraction of the bounding-box diagonal.

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/IO/OFF.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Shape_detection/Region_growing/Region_growing.h>
#include <CGAL/Shape_detection/Region_growing/Region_growing_on_polygon_mesh.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_approximation/approximate_triangle_mesh.h>
#include <CGAL/version.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;
using Face = Mesh::Face_index;
namespace PMP = CGAL::Polygon_mesh_processing;
namespace SD = CGAL::Shape_detection;
namespace VSA = CGAL::Surface_mesh_approximation;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

[[noreturn]] void usage(const std::string& msg) {
  std::cerr << "cgal_segment: " << msg << "\n"
            << "usage: cgal_segment rg  MESH.off OUT.seg [--max-angle DEG] [--max-distance-rel F]"
               " [--min-region-size N]\n"
            << "       cgal_segment vsa MESH.off OUT.seg (--proxies N | --error-drop E)"
               " [--iterations N] [--relaxations N]\n";
  std::exit(2);
}

struct Options {
  std::string method, in, out;
  double max_angle = 20.0, max_distance_rel = 0.01;
  std::size_t min_region_size = 1;
  std::size_t proxies = 0, iterations = 20, relaxations = 5;
  double error_drop = 0.0;
};

Options parse(int argc, char** argv) {
  if (argc < 4) usage("expected METHOD MESH OUT");
  Options o;
  o.method = argv[1];
  o.in = argv[2];
  o.out = argv[3];
  if (o.method != "rg" && o.method != "vsa") usage("METHOD is rg or vsa");
  for (int i = 4; i < argc; i += 2) {
    const std::string k = argv[i];
    if (i + 1 >= argc) usage("missing value after " + k);
    const char* v = argv[i + 1];
    if (k == "--max-angle") o.max_angle = std::atof(v);
    else if (k == "--max-distance-rel") o.max_distance_rel = std::atof(v);
    else if (k == "--min-region-size") o.min_region_size = std::strtoul(v, nullptr, 10);
    else if (k == "--proxies") o.proxies = std::strtoul(v, nullptr, 10);
    else if (k == "--error-drop") o.error_drop = std::atof(v);
    else if (k == "--iterations") o.iterations = std::strtoul(v, nullptr, 10);
    else if (k == "--relaxations") o.relaxations = std::strtoul(v, nullptr, 10);
    else usage("unknown option " + k);
  }
  if (o.method == "vsa" && (o.proxies == 0) == (o.error_drop <= 0.0))
    usage("vsa needs exactly one of --proxies N (> 0) or --error-drop E (in (0, 1))");
  return o;
}

// Region growing: planes fitted by least squares, grown over edge-adjacent
// faces, seeds taken in order of local planarity (CGAL's recommended sorting).
// Returns the region of each mesh face, -1 where unassigned.
std::vector<long> region_growing(const Mesh& mesh, const Options& o, double diagonal) {
  using Neighbor_query = SD::Polygon_mesh::One_ring_neighbor_query<Mesh>;
  using Region_type = SD::Polygon_mesh::Least_squares_plane_fit_region<Kernel, Mesh>;
  using Sorting = SD::Polygon_mesh::Least_squares_plane_fit_sorting<Kernel, Mesh, Neighbor_query>;
  using Growing = SD::Region_growing<Mesh::Face_range, Neighbor_query, Region_type, Sorting::Seed_map>;

  const Mesh::Face_range face_range = faces(mesh);
  Neighbor_query neighbors(mesh);
  // The point maps default to null maps in CGAL 5.5: pass the mesh's own.
  Region_type region_type(mesh, o.max_distance_rel * diagonal, o.max_angle, o.min_region_size,
                          mesh.points());
  Sorting sorting(mesh, neighbors, mesh.points());
  sorting.sort();
  Growing growing(face_range, neighbors, region_type, sorting.seed_map());
  std::vector<std::vector<std::size_t>> regions;
  growing.detect(std::back_inserter(regions));

  std::vector<long> label(num_faces(mesh), -1);
  for (std::size_t r = 0; r < regions.size(); ++r)
    for (std::size_t i : regions[r]) label[i] = static_cast<long>(r);
  return label;
}

// VSA with the L2,1 metric and hierarchical seeding (deterministic: only
// CGAL's RANDOM seeding draws numbers), then a fixed number of iterations.
std::vector<long> vsa(Mesh& mesh, const Options& o) {
  auto proxy = mesh.add_property_map<Face, std::size_t>("f:proxy", 0).first;
  auto np = CGAL::parameters::seeding_method(VSA::HIERARCHICAL)
                .number_of_relaxations(o.relaxations)
                .number_of_iterations(o.iterations)
                .face_proxy_map(proxy);
  if (o.proxies > 0)
    VSA::approximate_triangle_mesh(mesh, np.max_number_of_proxies(o.proxies));
  else
    VSA::approximate_triangle_mesh(mesh, np.min_error_drop(o.error_drop));
  std::vector<long> label(num_faces(mesh));
  for (Face f : faces(mesh)) label[f.idx()] = static_cast<long>(proxy[f]);
  return label;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);

  std::vector<Point> points;
  std::vector<std::array<std::size_t, 3>> input;
  if (!CGAL::IO::read_OFF(o.in, points, input) || input.empty()) {
    std::cerr << "cgal_segment: cannot read triangles from " << o.in << "\n";
    return 1;
  }

  // The soup that becomes the mesh: input triangles with three distinct vertices.
  std::vector<std::array<std::size_t, 3>> soup;
  std::vector<std::size_t> input_of;  // mesh face -> input triangle
  for (std::size_t i = 0; i < input.size(); ++i) {
    const auto& t = input[i];
    if (t[0] != t[1] && t[1] != t[2] && t[0] != t[2]) {
      soup.push_back(t);
      input_of.push_back(i);
    }
  }
  double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
  for (const Point& p : points)
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], p[k]);
      hi[k] = std::max(hi[k], p[k]);
    }
  const double diagonal = std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                                    (hi[2] - lo[2]) * (hi[2] - lo[2]));

  // Orientation makes normals consistent and splits non-manifold vertices;
  // faces keep the soup's order, so mesh face i is soup triangle i.
  auto t0 = std::chrono::steady_clock::now();
  const bool oriented_without_splits = PMP::orient_polygon_soup(points, soup);
  Mesh mesh;
  PMP::polygon_soup_to_polygon_mesh(points, soup, mesh);
  const double build_seconds = seconds_since(t0);
  if (num_faces(mesh) != soup.size()) {
    std::cerr << "cgal_segment: " << soup.size() << " triangles but " << num_faces(mesh)
              << " mesh faces\n";
    return 1;
  }

  t0 = std::chrono::steady_clock::now();
  const std::vector<long> region = o.method == "rg" ? region_growing(mesh, o, diagonal) : vsa(mesh, o);
  const double segment_seconds = seconds_since(t0);

  std::vector<long> label(input.size(), -1);
  long next = 0;
  for (long r : region) next = std::max(next, r + 1);
  const long regions = next;
  for (std::size_t i = 0; i < region.size(); ++i) label[input_of[i]] = region[i];
  std::size_t singletons = 0;
  for (long& l : label)
    if (l < 0) {
      l = next++;
      ++singletons;
    }

  // CGAL replaces a proxy count of at least a third of the faces by that
  // third and a 0.1 error drop.
  const bool capped = o.proxies > 0 && o.proxies >= soup.size() / 3;

  std::ofstream out(o.out);
  for (long l : label) out << l << '\n';
  if (!out) {
    std::cerr << "cgal_segment: cannot write " << o.out << "\n";
    return 1;
  }
  std::printf(
      "{\"cgal\": \"%s\", \"method\": \"%s\", \"triangles\": %zu, \"mesh_faces\": %zu, \"regions\": %ld, "
      "\"singletons\": %zu, \"labels\": %ld, \"oriented_without_splits\": %s, "
      "\"proxies_capped\": %s, \"build_seconds\": %.6f, \"segment_seconds\": %.6f}\n",
      CGAL_VERSION_STR, o.method.c_str(), input.size(), soup.size(), regions, singletons, next,
      oriented_without_splits ? "true" : "false", capped ? "true" : "false", build_seconds,
      segment_seconds);
  return 0;
}
