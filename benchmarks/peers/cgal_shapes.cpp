// CGAL shape-detection peers for meshseg's fitted surfaces: labels each input
// triangle with a detected primitive (plane, cylinder, cone, sphere, torus)
// and says which kind each label is.
//
//   cgal_shapes ransac MESH.off OUT.seg [--points vertices|centroids] [--seed 0]
//   cgal_shapes rg     MESH.off OUT.seg
//
// ransac: CGAL::Shape_detection::Efficient_RANSAC (Schnabel, Wahl & Klein
//   2007) with planes, cylinders, cones, spheres and tori, on the mesh's
//   vertices with their area-weighted normals (default; a face takes the
//   shape of at least two of its three vertices) or on the face centroids
//   with the face normals (a face takes its centroid's shape).
// rg: CGAL region growing. Planes grown over the polygon mesh
//   (Polygon_mesh::Least_squares_plane_fit_region), cylinders and spheres
//   grown over the face centroids with face normals
//   (Point_set::Least_squares_{cylinder,sphere}_fit_region, neighbours: the
//   faces sharing a vertex); the three candidate sets are merged greedily,
//   larger area first, each region keeping the faces no larger region took.
//
// Parameters are derived from the mesh, never per part (D: bounding-box
// diagonal; sigma: the noise estimate below; n: the number of points):
//   epsilon          max(0.01 D, 3 sigma)    (CGAL's default is 0.01 D)
//   cluster_epsilon  max(0.01 D, mean edge)  (the sampling spacing)
//   normal_threshold 0.9, about 25.8 deg     (CGAL's default)
//   min_points       max(3, ceil(0.01 n))    (CGAL's default is 0.01 n)
//   probability      0.01                    (CGAL 5.5's Parameters default)
// Region growing uses the same distance (epsilon), angle (acos 0.9) and
// minimum size; cylinders and spheres with a radius above D are rejected (at
// the part's scale they are planes). sigma = 1.4826 x the median, over the
// smooth vertices (every incident face normal within acos 0.9 of the vertex
// normal), of the distance from the vertex to the plane through the
// centroid of its one-ring neighbours with the vertex normal: it counts
// curvature as noise too, so it over-estimates.
//
// Randomness: RANSAC draws from CGAL::get_default_random() and the cylinder
// fits of region growing shuffle with std::rand; both are seeded with --seed
// (default 0), so repeated runs give identical labels.
//
// Output: OUT.seg, one integer label per input triangle per line, in input
// order. Labels 0 .. shapes-1 are the shapes; every triangle no shape takes
// (and every triangle with a repeated vertex index) gets a label of its own
// after them, of kind "unassigned". stdout: one JSON line with the counts,
// the parameters, "kinds" (one per label) and two wall times excluding file
// I/O: build_seconds (orienting the soup, normals, the halfedge mesh) and
// detect_seconds (the CGAL detection and the face assignment).

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/IO/OFF.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Random.h>
#include <CGAL/Shape_detection/Efficient_RANSAC.h>
#include <CGAL/Shape_detection/Region_growing/Region_growing.h>
#include <CGAL/Shape_detection/Region_growing/Region_growing_on_point_set.h>
#include <CGAL/Shape_detection/Region_growing/Region_growing_on_polygon_mesh.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/property_map.h>
#include <CGAL/version.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Vector = Kernel::Vector_3;
using Mesh = CGAL::Surface_mesh<Point>;
using Pwn = std::pair<Point, Vector>;
using Pwn_vector = std::vector<Pwn>;
using Point_map = CGAL::First_of_pair_property_map<Pwn>;
using Normal_map = CGAL::Second_of_pair_property_map<Pwn>;
using Triangle = std::array<std::size_t, 3>;
namespace PMP = CGAL::Polygon_mesh_processing;
namespace SD = CGAL::Shape_detection;

namespace {

constexpr double kNormalThreshold = 0.9;  // CGAL's default, cos(25.8 deg)
constexpr double kProbability = 0.01;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

[[noreturn]] void usage(const std::string& msg) {
  std::cerr << "cgal_shapes: " << msg << "\n"
            << "usage: cgal_shapes ransac MESH.off OUT.seg [--points vertices|centroids] [--seed N]\n"
            << "       cgal_shapes rg     MESH.off OUT.seg [--seed N]\n";
  std::exit(2);
}

struct Options {
  std::string method, in, out, points = "vertices";
  unsigned seed = 0;
};

Options parse(int argc, char** argv) {
  if (argc < 4) usage("expected METHOD MESH OUT");
  Options o;
  o.method = argv[1];
  o.in = argv[2];
  o.out = argv[3];
  if (o.method != "ransac" && o.method != "rg") usage("METHOD is ransac or rg");
  for (int i = 4; i < argc; i += 2) {
    const std::string k = argv[i];
    if (i + 1 >= argc) usage("missing value after " + k);
    const std::string v = argv[i + 1];
    if (k == "--points" && o.method == "ransac") o.points = v;
    else if (k == "--seed") o.seed = static_cast<unsigned>(std::strtoul(v.c_str(), nullptr, 10));
    else usage("unknown option " + k);
  }
  if (o.points != "vertices" && o.points != "centroids") usage("--points is vertices or centroids");
  return o;
}

// The mesh as the detectors see it: an oriented soup, its face and vertex
// normals (area weighted), centroids, and the derived parameters.
struct Input {
  std::vector<Point> points;
  std::vector<Triangle> soup;
  std::vector<Vector> face_normal;  // unit (zero for a zero-area face)
  std::vector<double> face_area;
  std::vector<Vector> vertex_normal;  // unit area-weighted sum (zero if none)
  std::vector<Point> centroid;
  double diagonal = 0, mean_edge = 0, sigma = 0, epsilon = 0, cluster_epsilon = 0;
  std::size_t smooth_vertices = 0;
};

Vector unit(const Vector& v) {
  const double n = std::sqrt(v.squared_length());
  return n > 0 ? v / n : Vector(0, 0, 0);
}

void derive(Input& in) {
  const std::size_t nv = in.points.size(), nf = in.soup.size();
  double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
  for (const Point& p : in.points)
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], p[k]);
      hi[k] = std::max(hi[k], p[k]);
    }
  in.diagonal = std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                          (hi[2] - lo[2]) * (hi[2] - lo[2]));
  in.face_normal.resize(nf);
  in.face_area.resize(nf);
  in.centroid.resize(nf);
  std::vector<Vector> vsum(nv, Vector(0, 0, 0));
  std::vector<std::vector<std::size_t>> ring(nv);
  double edge_sum = 0;
  for (std::size_t i = 0; i < nf; ++i) {
    const Point &a = in.points[in.soup[i][0]], &b = in.points[in.soup[i][1]], &c = in.points[in.soup[i][2]];
    const Vector cr = CGAL::cross_product(b - a, c - a);  // twice the area, along the normal
    in.face_area[i] = 0.5 * std::sqrt(cr.squared_length());
    in.face_normal[i] = unit(cr);
    in.centroid[i] = CGAL::centroid(a, b, c);
    for (int k = 0; k < 3; ++k) {
      const std::size_t u = in.soup[i][k], w = in.soup[i][(k + 1) % 3];
      vsum[u] = vsum[u] + 0.5 * cr;
      ring[u].push_back(w);
      ring[w].push_back(u);
      edge_sum += std::sqrt(CGAL::squared_distance(in.points[u], in.points[w]));
    }
  }
  in.mean_edge = nf ? edge_sum / (3.0 * nf) : 0.0;  // interior edges counted twice, like their faces
  in.vertex_normal.resize(nv);
  for (std::size_t v = 0; v < nv; ++v) in.vertex_normal[v] = unit(vsum[v]);

  // Noise: distance of each smooth vertex to the plane through its one-ring's centroid.
  std::vector<bool> smooth(nv, true);
  for (std::size_t i = 0; i < nf; ++i)
    for (std::size_t v : in.soup[i])
      if (in.face_normal[i] * in.vertex_normal[v] < kNormalThreshold) smooth[v] = false;
  std::vector<double> dist;
  for (std::size_t v = 0; v < nv; ++v) {
    auto& r = ring[v];
    std::sort(r.begin(), r.end());
    r.erase(std::unique(r.begin(), r.end()), r.end());
    if (!smooth[v] || r.size() < 3 || in.vertex_normal[v] == Vector(0, 0, 0)) continue;
    double c[3] = {0, 0, 0};
    for (std::size_t w : r)
      for (int k = 0; k < 3; ++k) c[k] += in.points[w][k] / r.size();
    dist.push_back(std::abs(in.vertex_normal[v] * (in.points[v] - Point(c[0], c[1], c[2]))));
  }
  in.smooth_vertices = dist.size();
  if (!dist.empty()) {
    std::nth_element(dist.begin(), dist.begin() + dist.size() / 2, dist.end());
    in.sigma = 1.4826 * dist[dist.size() / 2];
  }
  in.epsilon = std::max(0.01 * in.diagonal, 3.0 * in.sigma);
  in.cluster_epsilon = std::max(0.01 * in.diagonal, in.mean_edge);
}

std::size_t min_points(std::size_t n) {
  return std::max<std::size_t>(3, static_cast<std::size_t>(std::ceil(0.01 * n)));
}

// A detection: the shape of each soup face (-1: none) and the kind of each shape.
struct Detection {
  std::vector<long> face_shape;
  std::vector<std::string> kinds;
  std::size_t points = 0, assigned_points = 0, min_points = 0;
};

template <class Traits>
std::string ransac_kind(const SD::Shape_base<Traits>* s) {
  if (dynamic_cast<const SD::Plane<Traits>*>(s)) return "plane";
  if (dynamic_cast<const SD::Cylinder<Traits>*>(s)) return "cylinder";
  if (dynamic_cast<const SD::Cone<Traits>*>(s)) return "cone";
  if (dynamic_cast<const SD::Sphere<Traits>*>(s)) return "sphere";
  if (dynamic_cast<const SD::Torus<Traits>*>(s)) return "torus";
  return "other";
}

Detection ransac(const Input& in, const Options& o) {
  using Traits = SD::Efficient_RANSAC_traits<Kernel, Pwn_vector, Point_map, Normal_map>;
  using Ransac = SD::Efficient_RANSAC<Traits>;
  const bool on_vertices = o.points == "vertices";
  Pwn_vector pwn;
  if (on_vertices)
    for (std::size_t v = 0; v < in.points.size(); ++v) pwn.emplace_back(in.points[v], in.vertex_normal[v]);
  else
    for (std::size_t i = 0; i < in.soup.size(); ++i) pwn.emplace_back(in.centroid[i], in.face_normal[i]);

  Ransac ransac;
  ransac.set_input(pwn);
  ransac.add_shape_factory<SD::Plane<Traits>>();
  ransac.add_shape_factory<SD::Cylinder<Traits>>();
  ransac.add_shape_factory<SD::Cone<Traits>>();
  ransac.add_shape_factory<SD::Sphere<Traits>>();
  ransac.add_shape_factory<SD::Torus<Traits>>();
  Ransac::Parameters p;
  p.probability = kProbability;
  p.min_points = min_points(pwn.size());
  p.epsilon = in.epsilon;
  p.cluster_epsilon = in.cluster_epsilon;
  p.normal_threshold = kNormalThreshold;
  ransac.detect(p);

  Detection d;
  d.points = pwn.size();
  d.min_points = p.min_points;
  std::vector<long> point_shape(pwn.size(), -1);
  for (const auto& s : ransac.shapes()) {
    const long id = static_cast<long>(d.kinds.size());
    d.kinds.push_back(ransac_kind<Traits>(s.get()));
    for (std::size_t i : s->indices_of_assigned_points()) point_shape[i] = id;
    d.assigned_points += s->indices_of_assigned_points().size();
  }
  d.face_shape.assign(in.soup.size(), -1);
  for (std::size_t i = 0; i < in.soup.size(); ++i) {
    if (!on_vertices) {
      d.face_shape[i] = point_shape[i];
      continue;
    }
    const long a = point_shape[in.soup[i][0]], b = point_shape[in.soup[i][1]], c = point_shape[in.soup[i][2]];
    if (a >= 0 && (a == b || a == c)) d.face_shape[i] = a;
    else if (b >= 0 && b == c) d.face_shape[i] = b;
  }
  return d;
}

// The neighbourhood of point-set region growing on face centroids (CGAL's
// NeighborQuery concept): the faces sharing a vertex with the face whose
// normal is within acos(normal_threshold) of its own. CGAL's cylinder and
// sphere regions accept their first 6 items unchecked (a fit needs them);
// without the normal condition those would cross sharp edges, since every
// face of a CAD cylinder touches its rims.
struct Face_neighbors {
  std::vector<std::vector<std::size_t>> adj;
  explicit Face_neighbors(const Input& in) : adj(in.soup.size()) {
    std::vector<std::vector<std::size_t>> at(in.points.size());
    for (std::size_t i = 0; i < in.soup.size(); ++i)
      for (std::size_t v : in.soup[i]) at[v].push_back(i);
    for (std::size_t i = 0; i < in.soup.size(); ++i) {
      for (std::size_t v : in.soup[i])
        for (std::size_t j : at[v])
          if (j != i && in.face_normal[i] * in.face_normal[j] >= kNormalThreshold) adj[i].push_back(j);
      std::sort(adj[i].begin(), adj[i].end());
      adj[i].erase(std::unique(adj[i].begin(), adj[i].end()), adj[i].end());
    }
  }
  void operator()(const std::size_t i, std::vector<std::size_t>& out) const { out = adj[i]; }
};

// Items of point-set region growing are face indices, mapped to the face
// centroids and normals. (CGAL 5.5's cylinder and sphere fits take a
// reference to the point of a temporary copy of each item: with items that
// hold their point, such as std::pair, the reference dangles and the fits
// come out as NaN; with index items the maps return references into the
// arrays below, which live on.)
using Item_range = std::vector<std::size_t>;
using Centroid_map = CGAL::Pointer_property_map<Point>::const_type;
using Face_normal_map = CGAL::Pointer_property_map<Vector>::const_type;

template <class Region, class Sorting>
void grow_points(const Item_range& items, Face_neighbors& nb, Region& region, Sorting& sorting,
                 const std::string& kind,
                 std::vector<std::pair<std::vector<std::size_t>, std::string>>& candidates) {
  sorting.sort();
  SD::Region_growing<Item_range, Face_neighbors, Region, typename Sorting::Seed_map> growing(
      items, nb, region, sorting.seed_map());
  std::vector<std::vector<std::size_t>> regions;
  growing.detect(std::back_inserter(regions));
  for (auto& r : regions) candidates.emplace_back(std::move(r), kind);
}

Detection region_growing(const Input& in, const Mesh& mesh) {
  const double max_angle = std::acos(kNormalThreshold) * 180.0 / CGAL_PI;
  const std::size_t min_size = min_points(in.soup.size());
  std::vector<std::pair<std::vector<std::size_t>, std::string>> candidates;

  {  // planes on the polygon mesh, every face in one (min_region_size 1)
    using Neighbor_query = SD::Polygon_mesh::One_ring_neighbor_query<Mesh>;
    using Region_type = SD::Polygon_mesh::Least_squares_plane_fit_region<Kernel, Mesh>;
    using Sorting = SD::Polygon_mesh::Least_squares_plane_fit_sorting<Kernel, Mesh, Neighbor_query>;
    using Growing = SD::Region_growing<Mesh::Face_range, Neighbor_query, Region_type, Sorting::Seed_map>;
    const Mesh::Face_range face_range = faces(mesh);
    Neighbor_query neighbors(mesh);
    Region_type region_type(mesh, in.epsilon, max_angle, 1, mesh.points());
    Sorting sorting(mesh, neighbors, mesh.points());
    sorting.sort();
    Growing growing(face_range, neighbors, region_type, sorting.seed_map());
    std::vector<std::vector<std::size_t>> regions;
    growing.detect(std::back_inserter(regions));
    for (auto& r : regions) candidates.emplace_back(std::move(r), "plane");
  }
  Item_range items(in.soup.size());
  std::iota(items.begin(), items.end(), 0);
  const Centroid_map points = CGAL::make_property_map(in.centroid.data());
  const Face_normal_map normals = CGAL::make_property_map(in.face_normal.data());
  Face_neighbors nb(in);
  {
    using Region =
        SD::Point_set::Least_squares_cylinder_fit_region<Kernel, Item_range, Centroid_map, Face_normal_map>;
    using Sorting = SD::Point_set::Least_squares_cylinder_fit_sorting<Kernel, Item_range, Face_neighbors,
                                                                       Centroid_map, Face_normal_map>;
    Region region(items, in.epsilon, max_angle, min_size, 0.0, in.diagonal, points, normals);
    Sorting sorting(items, nb, points, normals);
    grow_points(items, nb, region, sorting, "cylinder", candidates);
  }
  {
    using Region =
        SD::Point_set::Least_squares_sphere_fit_region<Kernel, Item_range, Centroid_map, Face_normal_map>;
    using Sorting = SD::Point_set::Least_squares_sphere_fit_sorting<Kernel, Item_range, Face_neighbors, Centroid_map>;
    Region region(items, in.epsilon, max_angle, min_size, 0.0, in.diagonal, points, normals);
    Sorting sorting(items, nb, points);
    grow_points(items, nb, region, sorting, "sphere", candidates);
  }

  // Larger area first (ties: planes, then cylinders, then spheres, in
  // detection order); each region keeps the faces not yet taken.
  std::vector<double> area(candidates.size(), 0.0);
  for (std::size_t c = 0; c < candidates.size(); ++c)
    for (std::size_t i : candidates[c].first) area[c] += in.face_area[i];
  std::vector<std::size_t> order(candidates.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return area[a] > area[b]; });
  Detection d;
  d.points = in.soup.size();
  d.min_points = min_size;
  d.face_shape.assign(in.soup.size(), -1);
  for (std::size_t c : order) {
    const long id = static_cast<long>(d.kinds.size());
    std::size_t taken = 0;
    for (std::size_t i : candidates[c].first)
      if (d.face_shape[i] < 0) {
        d.face_shape[i] = id;
        ++taken;
      }
    if (taken == 0) continue;
    d.kinds.push_back(candidates[c].second);
    d.assigned_points += taken;
  }
  return d;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  // CGAL 5.5's region growing prints "- wrong value: nan" on std::cout for
  // degenerate cylinder fits; the report goes through stdio, std::cout is muted.
  std::cout.rdbuf(nullptr);
  std::srand(o.seed);
  CGAL::get_default_random() = CGAL::Random(o.seed);

  Input in;
  std::vector<Triangle> input;
  if (!CGAL::IO::read_OFF(o.in, in.points, input) || input.empty()) {
    std::cerr << "cgal_shapes: cannot read triangles from " << o.in << "\n";
    return 1;
  }
  std::vector<std::size_t> input_of;  // soup face -> input triangle
  for (std::size_t i = 0; i < input.size(); ++i) {
    const auto& t = input[i];
    if (t[0] != t[1] && t[1] != t[2] && t[0] != t[2]) {
      in.soup.push_back(t);
      input_of.push_back(i);
    }
  }
  if (in.soup.empty()) {
    std::cerr << "cgal_shapes: no triangle with three distinct vertices in " << o.in << "\n";
    return 1;
  }

  // Orientation makes the vertex normals meaningful (and splits non-manifold
  // vertices); faces keep the soup's order.
  auto t0 = std::chrono::steady_clock::now();
  const bool oriented_without_splits = PMP::orient_polygon_soup(in.points, in.soup);
  Mesh mesh;
  if (o.method == "rg") {
    PMP::polygon_soup_to_polygon_mesh(in.points, in.soup, mesh);
    if (num_faces(mesh) != in.soup.size()) {
      std::cerr << "cgal_shapes: " << in.soup.size() << " triangles but " << num_faces(mesh) << " mesh faces\n";
      return 1;
    }
  }
  derive(in);
  const double build_seconds = seconds_since(t0);

  t0 = std::chrono::steady_clock::now();
  Detection d = o.method == "ransac" ? ransac(in, o) : region_growing(in, mesh);
  const double detect_seconds = seconds_since(t0);

  const long shapes = static_cast<long>(d.kinds.size());
  std::vector<long> label(input.size(), -1);
  for (std::size_t i = 0; i < d.face_shape.size(); ++i) label[input_of[i]] = d.face_shape[i];
  long next = shapes;
  std::size_t unassigned = 0;
  for (long& l : label)
    if (l < 0) {
      l = next++;
      ++unassigned;
    }

  std::ofstream out(o.out);
  for (long l : label) out << l << '\n';
  if (!out) {
    std::cerr << "cgal_shapes: cannot write " << o.out << "\n";
    return 1;
  }
  std::string kinds = "[";
  for (long l = 0; l < next; ++l)
    kinds += (l ? ", \"" : "\"") + (l < shapes ? d.kinds[l] : std::string("unassigned")) + "\"";
  kinds += "]";
  std::printf(
      "{\"cgal\": \"%s\", \"method\": \"%s\", \"points\": \"%s\", \"seed\": %u, \"triangles\": %zu, "
      "\"shapes\": %ld, \"unassigned\": %zu, \"labels\": %ld, \"detector_points\": %zu, "
      "\"assigned_points\": %zu, \"diagonal\": %.17g, \"mean_edge\": %.17g, \"sigma\": %.17g, "
      "\"smooth_vertices\": %zu, \"epsilon\": %.17g, \"cluster_epsilon\": %.17g, \"normal_threshold\": %g, "
      "\"min_points\": %zu, \"probability\": %g, \"oriented_without_splits\": %s, "
      "\"build_seconds\": %.6f, \"detect_seconds\": %.6f, \"kinds\": %s}\n",
      CGAL_VERSION_STR, o.method.c_str(), o.method == "rg" ? "centroids" : o.points.c_str(), o.seed,
      input.size(), shapes, unassigned, next, d.points, d.assigned_points, in.diagonal, in.mean_edge, in.sigma,
      in.smooth_vertices, in.epsilon, in.cluster_epsilon, kNormalThreshold, d.min_points, kProbability,
      oriented_without_splits ? "true" : "false", build_seconds, detect_seconds, kinds.c_str());
  return 0;
}
