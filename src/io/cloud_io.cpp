#include <pcl_subsym/io/cloud_io.h>

#include <pcl/PCLPointCloud2.h>
#include <pcl/PolygonMesh.h>
#include <pcl/common/common.h>
#include <pcl/common/io.h>
#include <pcl/common/pca.h>
#include <pcl/conversions.h>
#include <pcl/features/normal_3d.h>
#include <pcl/features/normal_3d_omp.h>
#include <pcl/io/obj_io.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/kdtree/kdtree_flann.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <queue>
#include <sstream>

#include <omp.h>

namespace fs = std::filesystem;

namespace pcl_subsym
{

namespace
{
std::string
lowerExtension (const std::string& path)
{
  std::string ext = fs::path (path).extension ().string ();
  std::transform (ext.begin (), ext.end (), ext.begin (), [] (unsigned char c) { return std::tolower (c); });
  return ext;
}

/** PCL's readers trust their headers: a garbage or truncated file can crash them
  * (pcl::PCDReader::read segfaults on a file whose "header" is prose). So we check the
  * header and the body size ourselves before handing the file to PCL. */
void
checkPcdFile (const std::string& path)
{
  std::ifstream in (path, std::ios::binary);
  std::string line;
  std::size_t nfields = 0, nsize = 0, ntype = 0, ncount = 0, points = 0, width = 0, height = 1;
  std::size_t point_bytes = 0;
  std::vector<std::size_t> sizes, counts;
  std::string data;
  bool have_points = false, have_width = false;
  for (int lineno = 1; std::getline (in, line); ++lineno) {
    if (lineno > 200)
      throw InputError (path, "not a valid PCD file (no DATA line in the header)");
    if (!line.empty () && line.back () == '\r')
      line.pop_back ();
    if (line.empty () || line[0] == '#')
      continue;
    std::istringstream ls (line);
    std::string key;
    ls >> key;
    std::vector<std::string> vals;
    for (std::string v; ls >> v;)
      vals.push_back (v);
    auto number = [&] (const std::string& v) -> std::size_t {
      if (v.empty () || v.find_first_not_of ("0123456789") != std::string::npos)
        throw InputError (path, "not a valid PCD file (bad number '" + v + "' on header line " +
                                    std::to_string (lineno) + ")");
      return static_cast<std::size_t> (std::stoull (v));
    };
    if (key == "VERSION" || key == "VIEWPOINT")
      continue;
    if (key == "FIELDS")
      nfields = vals.size ();
    else if (key == "SIZE") {
      nsize = vals.size ();
      for (const auto& v : vals) {
        sizes.push_back (number (v));
        if (sizes.back () != 1 && sizes.back () != 2 && sizes.back () != 4 && sizes.back () != 8)
          throw InputError (path, "not a valid PCD file (field size " + v + ")");
      }
    }
    else if (key == "TYPE") {
      ntype = vals.size ();
      for (const auto& v : vals)
        if (v != "I" && v != "U" && v != "F")
          throw InputError (path, "not a valid PCD file (field type '" + v + "')");
    }
    else if (key == "COUNT") {
      ncount = vals.size ();
      for (const auto& v : vals)
        counts.push_back (number (v));
    }
    else if (key == "WIDTH" && vals.size () == 1) {
      width = number (vals[0]);
      have_width = true;
    }
    else if (key == "HEIGHT" && vals.size () == 1)
      height = number (vals[0]);
    else if (key == "POINTS" && vals.size () == 1) {
      points = number (vals[0]);
      have_points = true;
    }
    else if (key == "DATA" && vals.size () == 1) {
      data = vals[0];
      break;
    }
    else
      throw InputError (path, "not a valid PCD file (unexpected header line " + std::to_string (lineno) + ")");
  }
  if (data.empty ())
    throw InputError (path, "not a valid PCD file (no DATA line in the header)");
  if (nfields == 0 || nsize != nfields || ntype != nfields || (ncount && ncount != nfields))
    throw InputError (path, "not a valid PCD file (FIELDS, SIZE, TYPE and COUNT disagree)");
  if (!have_points && !have_width)
    throw InputError (path, "not a valid PCD file (no POINTS or WIDTH)");
  if (!have_points)
    points = width * height;
  if (have_width && width * height != points)
    throw InputError (path, "not a valid PCD file (WIDTH x HEIGHT differs from POINTS)");
  for (std::size_t f = 0; f < nfields; ++f)
    point_bytes += sizes[f] * (ncount ? counts[f] : 1);

  const std::streamoff body = in.tellg ();
  in.seekg (0, std::ios::end);
  const std::streamoff remaining = in.tellg () - body;
  const std::string truncated = "truncated PCD data (the header announces " + std::to_string (points) + " points)";
  if (data == "binary") {
    if (static_cast<std::size_t> (remaining) < points * point_bytes)
      throw InputError (path, truncated);
  }
  else if (data == "binary_compressed") {
    if (points == 0)
      return;
    in.seekg (body);
    std::uint32_t sizes2[2] = {0, 0};
    in.read (reinterpret_cast<char*> (sizes2), sizeof sizes2);
    if (!in || static_cast<std::size_t> (remaining) < 8 + sizes2[0])
      throw InputError (path, truncated);
    if (sizes2[1] != points * point_bytes)
      throw InputError (path, "corrupt compressed PCD data (size disagrees with the header)");
  }
  else if (data == "ascii") {
    in.seekg (body);
    std::size_t rows = 0;
    while (std::getline (in, line))
      rows += line.find_first_not_of (" \t\r") != std::string::npos;
    if (rows < points)
      throw InputError (path, truncated + ", found " + std::to_string (rows));
  }
  else
    throw InputError (path, "not a valid PCD file (DATA " + data + ")");
}

/** The same for PLY: a well-formed header, and a body at least as long as the vertices
  * (and, for ASCII, as many rows as vertices and faces) it announces. */
void
checkPlyFile (const std::string& path)
{
  std::ifstream in (path, std::ios::binary);
  std::string line;
  if (!std::getline (in, line) || (line != "ply" && line != "ply\r"))
    throw InputError (path, "not a valid PLY file (no 'ply' magic line)");
  std::string format;
  std::size_t rows = 0, vertex_bytes = 0, vertices = 0;
  bool in_vertex = false, vertex_fixed = true, ended = false;
  const auto type_size = [] (const std::string& t) -> std::size_t {
    if (t == "char" || t == "uchar" || t == "int8" || t == "uint8")
      return 1;
    if (t == "short" || t == "ushort" || t == "int16" || t == "uint16")
      return 2;
    if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32")
      return 4;
    if (t == "double" || t == "float64")
      return 8;
    return 0;
  };
  for (int lineno = 2; std::getline (in, line); ++lineno) {
    if (lineno > 1000)
      break;
    if (!line.empty () && line.back () == '\r')
      line.pop_back ();
    std::istringstream ls (line);
    std::string key;
    ls >> key;
    if (key == "format")
      ls >> format;
    else if (key == "comment" || key == "obj_info" || key.empty ())
      continue;
    else if (key == "element") {
      std::string name;
      long long count = -1;
      ls >> name >> count;
      if (!ls || count < 0)
        throw InputError (path, "not a valid PLY file (bad element line " + std::to_string (lineno) + ")");
      in_vertex = name == "vertex";
      if (in_vertex)
        vertices = static_cast<std::size_t> (count);
      rows += static_cast<std::size_t> (count);
    }
    else if (key == "property") {
      std::string type;
      ls >> type;
      if (type == "list") {
        if (in_vertex)
          vertex_fixed = false;
      }
      else if (type_size (type) == 0)
        throw InputError (path, "not a valid PLY file (unknown property type '" + type + "')");
      else if (in_vertex)
        vertex_bytes += type_size (type);
    }
    else if (key == "end_header") {
      ended = true;
      break;
    }
    else
      throw InputError (path, "not a valid PLY file (unexpected header line " + std::to_string (lineno) + ")");
  }
  if (!ended)
    throw InputError (path, "not a valid PLY file (no end_header)");
  if (format != "ascii" && format != "binary_little_endian" && format != "binary_big_endian")
    throw InputError (path, "not a valid PLY file (format '" + format + "')");
  const std::streamoff body = in.tellg ();
  in.seekg (0, std::ios::end);
  const std::streamoff remaining = in.tellg () - body;
  const std::string truncated = "truncated PLY data (the header announces " + std::to_string (vertices) + " vertices)";
  if (format == "ascii") {
    in.seekg (body);
    std::size_t found = 0;
    while (std::getline (in, line))
      found += line.find_first_not_of (" \t\r") != std::string::npos;
    if (found < rows)
      throw InputError (path, truncated);
  }
  else if (vertex_fixed && static_cast<std::size_t> (remaining) < vertices * vertex_bytes)
    throw InputError (path, truncated);
}

/** Reads the file into a blob (+ faces). PCL's readers report problems on the console
  * and by return code only; we turn the return code into an InputError. */
void
readBlob (const std::string& path, const std::string& ext, pcl::PCLPointCloud2& blob,
          std::vector<pcl::Vertices>& polygons, Eigen::Vector4f& origin)
{
  origin = Eigen::Vector4f::Zero ();
  if (ext == ".pcd") {
    checkPcdFile (path);
    pcl::PCDReader reader;
    Eigen::Quaternionf orientation;
    int version = 0;
    // Reading the header alone first tells a truncated or malformed file apart.
    if (reader.readHeader (path, blob) < 0)
      throw InputError (path, "not a valid PCD file (unreadable header)");
    if (reader.read (path, blob, origin, orientation, version) < 0)
      throw InputError (path, "unreadable or truncated PCD data");
    // PCL accepts an ASCII body with fewer rows than the header announces.
    if (static_cast<std::size_t> (blob.width) * blob.height * blob.point_step != blob.data.size ())
      throw InputError (path, "truncated PCD data (fewer points than the header announces)");
    return;
  }
  if (ext == ".ply" || ext == ".obj") {
    pcl::PolygonMesh mesh;
    int rc = -1;
    if (ext == ".ply") {
      checkPlyFile (path);
      pcl::PLYReader reader;
      rc = reader.read (path, mesh);
    }
    else {
      pcl::OBJReader reader;
      rc = reader.read (path, mesh);
    }
    if (rc < 0)
      throw InputError (path, std::string ("unreadable or truncated ") + (ext == ".ply" ? "PLY" : "OBJ") + " file");
    blob = mesh.cloud;
    polygons = mesh.polygons;
    return;
  }
  throw InputError (path, "unknown file extension '" + ext + "' (expected .pcd, .ply, .obj, .xyz, .txt, .pts or .asc)");
}
} // namespace

void
checkDegenerate (const pcl::PointCloud<pcl::PointNormal>& cloud, const std::string& path, std::size_t min_points)
{
  if (cloud.empty ())
    throw InputError (path, "the cloud is empty (no finite points)");
  if (cloud.size () < min_points)
    throw InputError (path, "only " + std::to_string (cloud.size ()) + " finite points; at least " +
                                std::to_string (min_points) + " are needed");
  // Spread by principal components, in double precision about the centroid.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero ();
  for (const auto& p : cloud)
    mean += p.getVector3fMap ().cast<double> ();
  mean /= static_cast<double> (cloud.size ());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
  double max_abs = 0.0;
  for (const auto& p : cloud) {
    const Eigen::Vector3d d = p.getVector3fMap ().cast<double> () - mean;
    cov += d * d.transpose ();
    max_abs = std::max (max_abs, p.getVector3fMap ().cast<double> ().cwiseAbs ().maxCoeff ());
  }
  cov /= static_cast<double> (cloud.size ());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es (cov);
  const Eigen::Vector3d ev = es.eigenvalues ().cwiseMax (0.0); // ascending
  // Float coordinates carry ~6e-8 relative rounding; anything within a few hundred ulps
  // of a single point (or of a line) is that point (or that line).
  const double eps = 1e-5 * std::max (max_abs, 1e-30);
  if (std::sqrt (ev[2]) <= eps)
    throw InputError (path, "all " + std::to_string (cloud.size ()) + " points coincide");
  if (std::sqrt (ev[1]) <= std::max (eps, 1e-5 * std::sqrt (ev[2])))
    throw InputError (path, "all points lie on one line (no surface to analyse)");
}

ScaleInfo
computeScale (const pcl::PointCloud<pcl::PointNormal>& cloud)
{
  ScaleInfo s;
  if (cloud.empty ())
    return s;
  pcl::PointNormal lo, hi;
  pcl::getMinMax3D (cloud, lo, hi);
  const Eigen::Vector3d ext = (hi.getVector3fMap () - lo.getVector3fMap ()).cast<double> ();
  s.diagonal = ext.norm ();
  s.longest_side = ext.maxCoeff ();
  if (cloud.size () < 2)
    return s;

  // The spacing is a density, not a nearest-neighbour distance: h = sqrt(area per point),
  // from the ball of the k-th neighbour (k = 16, exact duplicates ignored). For points
  // spread over a surface at density rho, pi rho r_k^2 is Gamma(k, 1) distributed on an
  // i.i.d. (scanner-like) sampling, with median ~ k - 1/3, and about k on even samplings,
  // so h^2 = pi median(r_k^2) / (k - 1/3) measures the same h on random, jittered-grid and
  // scan-line samplings alike. The mean nearest-neighbour distance does not: it is ~0.5 h
  // on an i.i.d. sampling and ~0.85 h on a jittered grid, and every radius derived from it
  // shrank by a third on random samplings.
  constexpr int kNeighbours = 16;
  pcl::KdTreeFLANN<pcl::PointNormal> tree;
  tree.setInputCloud (cloud.makeShared ());
  const std::size_t samples = std::min<std::size_t> (cloud.size (), 20000);
  const double stride = static_cast<double> (cloud.size ()) / static_cast<double> (samples);
  const int k = static_cast<int> (std::min<std::size_t> (cloud.size (), 4 * kNeighbours));
  std::vector<int> idx (k);
  std::vector<float> d2 (k);
  std::vector<double> radius2;
  radius2.reserve (samples);
  const int used_k = std::min (kNeighbours, static_cast<int> (cloud.size ()) - 1);
  for (std::size_t i = 0; i < samples; ++i) {
    const std::size_t p = static_cast<std::size_t> (i * stride);
    const int found = tree.nearestKSearch (cloud[p], k, idx, d2);
    int distinct = 0;
    for (int j = 0; j < found; ++j)
      if (d2[j] > 0.0f && ++distinct == used_k) {
        radius2.push_back (static_cast<double> (d2[j]));
        break;
      }
  }
  if (!radius2.empty ()) {
    const auto mid = radius2.begin () + static_cast<std::ptrdiff_t> (radius2.size () / 2);
    std::nth_element (radius2.begin (), mid, radius2.end ());
    s.spacing = std::sqrt (M_PI * *mid / (static_cast<double> (used_k) - 1.0 / 3.0));
  }
  return s;
}

void
estimateNormals (pcl::PointCloud<pcl::PointNormal>& cloud, int k, int threads, const Eigen::Vector4f& sensor_origin)
{
  const auto input = cloud.makeShared ();
  pcl::search::KdTree<pcl::PointNormal>::Ptr tree (new pcl::search::KdTree<pcl::PointNormal>);
  tree->setInputCloud (input);
  pcl::NormalEstimationOMP<pcl::PointNormal, pcl::PointNormal> ne (static_cast<unsigned> (std::max (threads, 0)));
  ne.setInputCloud (input);
  ne.setSearchMethod (tree);
  ne.setKSearch (k);
  pcl::PointCloud<pcl::PointNormal> normals;
  ne.compute (normals);

  const std::size_t n = cloud.size ();
  std::vector<char> valid (n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f nn = normals[i].getNormalVector3fMap ();
    valid[i] = nn.allFinite () && nn.squaredNorm () > 0.5f;
    cloud[i].getNormalVector3fMap () = valid[i] ? nn : Eigen::Vector3f::Zero ();
    cloud[i].curvature = valid[i] ? normals[i].curvature : 0.0f;
  }

  if (sensor_origin.head<3> ().allFinite ()) {
    for (std::size_t i = 0; i < n; ++i)
      if (valid[i])
        pcl::flipNormalTowardsViewpoint (cloud[i], sensor_origin[0], sensor_origin[1], sensor_origin[2],
                                         cloud[i].normal_x, cloud[i].normal_y, cloud[i].normal_z);
  }
  else {
    // Sign propagation along a minimum spanning tree of the kNN graph (Hoppe et al.
    // 1992). Our own Prim over the kd-tree's neighbour lists: PCL has no consistent
    // orientation for unorganized clouds, and this avoids copying the graph into Boost.
    std::vector<std::vector<int>> nbrs (n);
    {
      std::vector<float> d2;
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads > 0 ? threads : omp_get_num_procs ()) private(d2)
      for (std::ptrdiff_t i = 0; i < static_cast<std::ptrdiff_t> (n); ++i)
        tree->nearestKSearch (static_cast<int> (i), k, nbrs[i], d2);
    }
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero ();
    for (const auto& p : cloud)
      centroid += p.getVector3fMap ().cast<double> ();
    centroid /= static_cast<double> (n);

    std::vector<char> done (n, 0);
    using Item = std::pair<float, std::pair<int, int>>; // (weight, (node, parent))
    std::vector<int> component;
    for (std::size_t seed = 0; seed < n; ++seed) {
      if (done[seed] || !valid[seed])
        continue;
      component.clear ();
      std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
      queue.push ({0.0f, {static_cast<int> (seed), -1}});
      while (!queue.empty ()) {
        const auto [w, np] = queue.top ();
        queue.pop ();
        const int node = np.first, parent = np.second;
        if (done[node])
          continue;
        done[node] = 1;
        component.push_back (node);
        if (parent >= 0 && cloud[node].getNormalVector3fMap ().dot (cloud[parent].getNormalVector3fMap ()) < 0.0f)
          cloud[node].getNormalVector3fMap () *= -1.0f;
        const Eigen::Vector3f nn = cloud[node].getNormalVector3fMap ();
        for (const int j : nbrs[node])
          if (!done[j] && valid[j])
            queue.push ({1.0f - std::abs (nn.dot (cloud[j].getNormalVector3fMap ())), {j, node}});
        (void) w;
      }
      long vote = 0;
      for (const int i : component) {
        const Eigen::Vector3d d = cloud[i].getVector3fMap ().cast<double> () - centroid;
        const double s = d.dot (cloud[i].getNormalVector3fMap ().cast<double> ());
        vote += s > 0 ? 1 : (s < 0 ? -1 : 0);
      }
      if (vote < 0)
        for (const int i : component)
          cloud[i].getNormalVector3fMap () *= -1.0f;
    }
  }

  // Points without an estimate (degenerate neighbourhoods) borrow the nearest valid one.
  std::vector<int> idx;
  std::vector<float> d2;
  for (std::size_t i = 0; i < n; ++i) {
    if (valid[i])
      continue;
    for (std::size_t kk = std::min<std::size_t> (n, 2 * k);; kk = std::min (n, 2 * kk)) {
      tree->nearestKSearch (static_cast<int> (i), static_cast<int> (kk), idx, d2);
      const auto it = std::find_if (idx.begin (), idx.end (), [&] (int j) { return valid[j] != 0; });
      if (it != idx.end ()) {
        cloud[i].getNormalVector3fMap () = cloud[*it].getNormalVector3fMap ();
        break;
      }
      if (kk == n)
        break;
    }
    if (!cloud[i].getNormalVector3fMap ().allFinite () || cloud[i].getNormalVector3fMap ().squaredNorm () < 0.5f)
      cloud[i].getNormalVector3fMap () = Eigen::Vector3f::UnitZ ();
  }
}

namespace
{

std::size_t
rowStep (const pcl::PCLPointCloud2& blob)
{
  return blob.row_step ? blob.row_step : static_cast<std::size_t> (blob.width) * blob.point_step;
}

/** What a file holds before the analysis cloud is built: positions in double, normals
  * if the file has them, the grid shape and sensor origin. */
struct RawPoints
{
  std::vector<Eigen::Vector3d> positions;
  std::vector<Eigen::Vector3f> normals; // empty when the file has none
  std::uint32_t width = 0, height = 1;
  Eigen::Vector4f origin = Eigen::Vector4f::Zero ();
};

bool
isXyzExtension (const std::string& ext)
{
  return ext == ".xyz" || ext == ".txt" || ext == ".pts" || ext == ".asc";
}

/** Parse one number token entirely (strtod: accepts nan/inf and exponents). */
bool
parseNumber (const std::string& tok, double& value)
{
  if (tok.empty ())
    return false;
  const char* b = tok.c_str ();
  char* e = nullptr;
  value = std::strtod (b, &e);
  return e == b + tok.size ();
}

void
readXyzText (const std::string& path, RawPoints& raw)
{
  std::ifstream in (path, std::ios::binary);
  if (!in)
    throw InputError (path, "cannot open the file for reading");
  std::string line;
  std::vector<std::string> toks;
  std::vector<double> vals;
  bool first = true, six_all = true, unit_all = true;
  std::vector<Eigen::Vector3f> normals;
  for (std::size_t lineno = 1; std::getline (in, line); ++lineno) {
    if (!line.empty () && line.back () == '\r')
      line.pop_back ();
    const std::size_t b = line.find_first_not_of (" \t");
    if (b == std::string::npos || line[b] == '#' || line.compare (b, 2, "//") == 0)
      continue;
    toks.clear ();
    std::string cur;
    for (const char c : line) {
      if (c == ' ' || c == '\t' || c == ',' || c == ';') {
        if (!cur.empty ())
          toks.push_back (cur);
        cur.clear ();
      }
      else
        cur += c;
    }
    if (!cur.empty ())
      toks.push_back (cur);
    if (toks.empty ())
      continue;
    vals.assign (toks.size (), 0.0);
    std::size_t bad = toks.size (), numeric = 0;
    for (std::size_t t = 0; t < toks.size (); ++t) {
      if (parseNumber (toks[t], vals[t]))
        ++numeric;
      else if (bad == toks.size ())
        bad = t;
    }
    if (first) {
      first = false;
      // Column names ("x y z nx ny nz"), or the point count of a .pts file.
      if (numeric == 0)
        continue;
      if (toks.size () == 1 && toks[0].find_first_not_of ("0123456789") == std::string::npos)
        continue;
    }
    if (bad != toks.size ())
      throw InputError (path, "line " + std::to_string (lineno) + ": '" + toks[bad] +
                                  "' is not a number (expected x y z [more columns])");
    if (toks.size () < 3)
      throw InputError (path, "line " + std::to_string (lineno) + ": expected at least 3 numbers (x y z), found " +
                                  std::to_string (toks.size ()));
    raw.positions.emplace_back (vals[0], vals[1], vals[2]);
    if (toks.size () != 6)
      six_all = false;
    if (six_all) {
      const Eigen::Vector3d n (vals[3], vals[4], vals[5]);
      const double len = n.norm ();
      if (!(std::abs (len - 1.0) <= 0.1))
        unit_all = false;
      normals.push_back (n.cast<float> ());
    }
  }
  if (in.bad ())
    throw InputError (path, "read error");
  if (six_all && unit_all && !raw.positions.empty ())
    raw.normals.swap (normals);
  raw.width = static_cast<std::uint32_t> (raw.positions.size ());
  raw.height = 1;
}

/** Positions (and normals) out of a blob, in double, whatever the fields' types; PCL's
  * fromPCLPointCloud2 would leave a double x uninitialised (no field match). */
void
blobToRaw (const std::string& path, const pcl::PCLPointCloud2& blob, RawPoints& raw)
{
  const pcl::PCLPointField *fx = blobField (blob, "x"), *fy = blobField (blob, "y"), *fz = blobField (blob, "z");
  if (!fx || !fy || !fz)
    throw InputError (path, "the file has no x, y, z point fields");
  const std::size_t n = static_cast<std::size_t> (blob.width) * blob.height;
  const auto fits = [&] (const pcl::PCLPointField* f) {
    const std::size_t size = pcl::getFieldSize (f->datatype);
    return size > 0 && f->offset + size <= blob.point_step;
  };
  if (!fits (fx) || !fits (fy) || !fits (fz) ||
      (n > 0 && (blob.height - 1) * rowStep (blob) +
                        static_cast<std::size_t> (blob.width) * blob.point_step > blob.data.size ()))
    throw InputError (path, "corrupt point data (fields or rows beyond the data)");
  raw.positions.resize (n);
  for (std::size_t i = 0; i < n; ++i)
    raw.positions[i] = Eigen::Vector3d (blobFieldValue (blob, *fx, i), blobFieldValue (blob, *fy, i), blobFieldValue (blob, *fz, i));
  const pcl::PCLPointField *nx = blobField (blob, "normal_x"), *ny = blobField (blob, "normal_y"),
                           *nz = blobField (blob, "normal_z");
  if (nx && ny && nz && fits (nx) && fits (ny) && fits (nz)) {
    raw.normals.resize (n);
    for (std::size_t i = 0; i < n; ++i)
      raw.normals[i] = Eigen::Vector3d (blobFieldValue (blob, *nx, i), blobFieldValue (blob, *ny, i), blobFieldValue (blob, *nz, i))
                           .cast<float> ();
  }
  raw.width = blob.width;
  raw.height = blob.height;
}

/** The recentring rule of LoadedCloud::offset. */
Eigen::Vector3d
recentringOffset (const std::vector<Eigen::Vector3d>& positions)
{
  Eigen::Vector3d lo = Eigen::Vector3d::Constant (std::numeric_limits<double>::infinity ());
  Eigen::Vector3d hi = -lo;
  bool any = false;
  for (const auto& p : positions)
    if (p.allFinite ()) {
      lo = lo.cwiseMin (p);
      hi = hi.cwiseMax (p);
      any = true;
    }
  if (!any)
    return Eigen::Vector3d::Zero ();
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const double extent = (hi - lo).maxCoeff ();
  const double far = centre.cwiseAbs ().maxCoeff ();
  if (far > 1e4 || far > 1e3 * extent)
    return centre;
  return Eigen::Vector3d::Zero ();
}
} // namespace

double
blobFieldValue (const pcl::PCLPointCloud2& blob, const pcl::PCLPointField& f, std::size_t i)
{
  const std::size_t row = blob.width ? i / blob.width : 0, col = blob.width ? i % blob.width : i;
  const std::uint8_t* p = blob.data.data () + row * rowStep (blob) + col * blob.point_step + f.offset;
  switch (f.datatype) {
  case pcl::PCLPointField::INT8: { std::int8_t v; std::memcpy (&v, p, 1); return v; }
  case pcl::PCLPointField::UINT8: { std::uint8_t v; std::memcpy (&v, p, 1); return v; }
  case pcl::PCLPointField::INT16: { std::int16_t v; std::memcpy (&v, p, 2); return v; }
  case pcl::PCLPointField::UINT16: { std::uint16_t v; std::memcpy (&v, p, 2); return v; }
  case pcl::PCLPointField::INT32: { std::int32_t v; std::memcpy (&v, p, 4); return v; }
  case pcl::PCLPointField::UINT32: { std::uint32_t v; std::memcpy (&v, p, 4); return v; }
  case pcl::PCLPointField::FLOAT32: { float v; std::memcpy (&v, p, 4); return v; }
  case pcl::PCLPointField::FLOAT64: { double v; std::memcpy (&v, p, 8); return v; }
  default: return std::numeric_limits<double>::quiet_NaN ();
  }
}

const pcl::PCLPointField*
blobField (const pcl::PCLPointCloud2& blob, const std::string& name)
{
  for (const auto& f : blob.fields)
    if (f.name == name)
      return &f;
  return nullptr;
}

LoadedCloud
loadCloud (const std::string& path, const LoadOptions& options)
{
  std::error_code ec;
  if (!fs::exists (path, ec))
    throw InputError (path, "no such file");
  if (fs::is_directory (path, ec))
    throw InputError (path, "is a directory, not a point cloud file");
  {
    std::ifstream probe (path, std::ios::binary);
    if (!probe)
      throw InputError (path, "cannot open the file for reading");
    if (probe.peek () == std::ifstream::traits_type::eof ())
      throw InputError (path, "the file is empty (0 bytes)");
  }
  const std::string ext = lowerExtension (path);

  LoadedCloud out;
  RawPoints raw;
  if (isXyzExtension (ext))
    readXyzText (path, raw);
  else {
    pcl::PCLPointCloud2 blob;
    readBlob (path, ext, blob, out.polygons, raw.origin);
    blobToRaw (path, blob, raw);
  }
  const bool file_normals = !raw.normals.empty ();
  const bool organized = raw.height > 1;
  out.num_input_points = raw.positions.size ();

  // Recentre georeferenced coordinates, in double, before the cast to float.
  out.offset = recentringOffset (raw.positions);
  Eigen::Vector4f origin = raw.origin;
  origin.head<3> () = (raw.origin.head<3> ().cast<double> () - out.offset).cast<float> ();

  // Keep finite points, remembering where each came from.
  out.cloud.reset (new pcl::PointCloud<pcl::PointNormal>);
  out.cloud->reserve (raw.positions.size ());
  out.input_index.reserve (raw.positions.size ());
  std::vector<int> new_index (raw.positions.size (), -1);
  bool normals_ok = file_normals;
  for (std::size_t i = 0; i < raw.positions.size (); ++i) {
    const Eigen::Vector3f pos = (raw.positions[i] - out.offset).cast<float> ();
    if (!raw.positions[i].allFinite () || !pos.allFinite ())
      continue;
    new_index[i] = static_cast<int> (out.cloud->size ());
    out.input_index.push_back (i);
    pcl::PointNormal q;
    q.getVector3fMap () = pos;
    q.normal_x = q.normal_y = q.normal_z = q.curvature = 0.0f;
    if (file_normals) {
      const Eigen::Vector3f nn = raw.normals[i];
      const float len = nn.norm ();
      if (!std::isfinite (len) || len < 1e-6f)
        normals_ok = false;
      else
        q.getNormalVector3fMap () = nn / len;
    }
    out.cloud->push_back (q);
  }
  out.num_dropped = raw.positions.size () - out.cloud->size ();
  // An organized cloud stays organized only without drops; the analysis needs no grid.
  if (out.num_dropped == 0 && organized) {
    out.cloud->width = raw.width;
    out.cloud->height = raw.height;
  }
  out.cloud->is_dense = true;

  // Faces on dropped points are removed; the rest are renumbered.
  if (out.num_dropped && !out.polygons.empty ()) {
    std::vector<pcl::Vertices> kept;
    kept.reserve (out.polygons.size ());
    for (const auto& f : out.polygons) {
      pcl::Vertices g;
      bool ok = true;
      for (const auto v : f.vertices) {
        if (v < 0 || static_cast<std::size_t> (v) >= new_index.size () || new_index[v] < 0) {
          ok = false;
          break;
        }
        g.vertices.push_back (new_index[v]);
      }
      if (ok)
        kept.push_back (g);
    }
    out.polygons.swap (kept);
  }
  for (const auto& f : out.polygons)
    for (const auto v : f.vertices)
      if (v < 0 || static_cast<std::size_t> (v) >= out.cloud->size ())
        throw InputError (path, "a face refers to vertex " + std::to_string (v) + " beyond the " +
                                    std::to_string (out.cloud->size ()) + " vertices");

  checkDegenerate (*out.cloud, path, std::max<std::size_t> (options.min_points, options.normal_k + 1));

  out.normals_from_file = normals_ok && !options.recompute_normals;
  if (!out.normals_from_file)
  {
    // A range image (organized cloud) is oriented toward its sensor origin.
    const float nan = std::numeric_limits<float>::quiet_NaN ();
    estimateNormals (*out.cloud, options.normal_k, options.threads,
                     organized ? origin : Eigen::Vector4f (nan, nan, nan, 0.0f));
  }
  out.scale = computeScale (*out.cloud);
  return out;
}

} // namespace pcl_subsym

namespace pcl_subsym
{

pcl::PCLPointCloud2
loadFileRows (const std::string& path)
{
  std::error_code ec;
  if (!fs::exists (path, ec))
    throw InputError (path, "no such file");
  const std::string ext = lowerExtension (path);
  pcl::PCLPointCloud2 blob;
  if (!isXyzExtension (ext)) {
    std::vector<pcl::Vertices> polygons;
    Eigen::Vector4f origin;
    readBlob (path, ext, blob, polygons, origin);
    return blob;
  }
  RawPoints raw;
  readXyzText (path, raw);
  const bool normals = !raw.normals.empty ();
  pcl::PointCloud<pcl::PointNormal> rows;
  rows.resize (raw.positions.size ());
  for (std::size_t i = 0; i < rows.size (); ++i) {
    rows[i].getVector3fMap () = raw.positions[i].cast<float> ();
    if (normals)
      rows[i].getNormalVector3fMap () = raw.normals[i];
  }
  if (normals)
    pcl::toPCLPointCloud2 (rows, blob);
  else {
    pcl::PointCloud<pcl::PointXYZ> xyz;
    pcl::copyPointCloud (rows, xyz);
    pcl::toPCLPointCloud2 (xyz, blob);
  }
  return blob;
}

} // namespace pcl_subsym
