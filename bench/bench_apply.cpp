/*
 * pcl_subsym_bench_apply denoise NOISY.pcd DENOISED.pcd TRUTH_PREFIX --radius R [-o F]
 * pcl_subsym_bench_apply complete INPUT.pcd COMPLETED.pcd TRUTH_PREFIX [--depth D] [-o F]
 *
 * Scores the applications against pcl_subsym_synth's ground truth, beside PCL's own
 * method on the same cloud in the same run:
 *  - denoise: the RMS point-to-clean-surface distance (to the tangent plane of the
 *    nearest clean sample, with the scene's exact normals from NOISY.pcd) of the
 *    instance points (truth instance != 0) and of the background, before, after
 *    DENOISED, and after pcl::MovingLeastSquares (order 2) of NOISY at R, 1.5 R and 2 R;
 *  - complete: of the points COMPLETED adds after INPUT's rows, the coverage (fraction
 *    of the removed truth points, TRUTH_PREFIX_hole.pcd, within 1 % of the scene's
 *    diagonal of an added point), the precision (fraction of added points within 1 % of
 *    the diagonal of the clean surface, truth and hole points together) and the added
 *    points farther than that from every removed point ("elsewhere"); the same for
 *    pcl::Poisson (depth D, default 9) of INPUT, whose "added" points are its mesh
 *    vertices farther than 2 mean spacings from every input point.
 * Prints JSON (and writes it to -o). Exit 0, 2 on bad usage or input, 1 otherwise.
 */
#include "bench_common.h"

#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/io/input_error.h>
#include <pcl_subsym/io/json_util.h>

#include <nlohmann/json.hpp>

#include <pcl/console/print.h>
#include <pcl/io/pcd_io.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/search/kdtree.h>
#include <pcl/surface/mls.h>
#include <pcl/surface/poisson.h>
#include <pcl/PolygonMesh.h>

#include <cmath>
#include <fstream>
#include <iostream>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

using namespace pcl_subsym;

namespace
{

const char* kUsage = "usage: pcl_subsym_bench_apply denoise NOISY.pcd DENOISED.pcd TRUTH_PREFIX --radius R [-o F]\n"
                     "       pcl_subsym_bench_apply complete INPUT.pcd COMPLETED.pcd TRUTH_PREFIX [--depth D] [-o F]\n";

using bench::Usage;

pcl::PCLPointCloud2
readBlob (const std::string& path)
{
  pcl::PCLPointCloud2 blob;
  if (pcl::io::loadPCDFile (path, blob) < 0)
    throw InputError (path, "unreadable PCD file");
  return blob;
}

std::vector<double>
column (const pcl::PCLPointCloud2& blob, const std::string& path, const std::string& name)
{
  const pcl::PCLPointField* f = blobField (blob, name);
  if (!f)
    throw InputError (path, "has no field '" + name + "'");
  std::vector<double> v (static_cast<std::size_t> (blob.width) * blob.height);
  for (std::size_t i = 0; i < v.size (); ++i)
    v[i] = blobFieldValue (blob, *f, i);
  return v;
}

pcl::PointCloud<pcl::PointXYZ>::Ptr
positions (const pcl::PCLPointCloud2& blob, const std::string& path)
{
  const auto x = column (blob, path, "x"), y = column (blob, path, "y"), z = column (blob, path, "z");
  auto c = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
  c->resize (x.size ());
  for (std::size_t i = 0; i < x.size (); ++i)
    (*c)[i] = pcl::PointXYZ (static_cast<float> (x[i]), static_cast<float> (y[i]), static_cast<float> (z[i]));
  return c;
}

/** Point-to-plane distances to the clean surface (nearest clean sample, its normal). */
struct CleanSurface
{
  pcl::PointCloud<pcl::PointXYZ>::Ptr points;
  std::vector<Eigen::Vector3f> normals;
  /** Per clean sample: its 16 nearest clean samples share its normal (within 10°). */
  std::vector<bool> flat;
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;

  void
  markFlat ()
  {
    flat.assign (points->size (), true);
    pcl::Indices nn;
    std::vector<float> d2;
    for (std::size_t i = 0; i < points->size (); ++i) {
      tree.nearestKSearch ((*points)[i], 16, nn, d2);
      for (const auto j : nn)
        if (normals[static_cast<std::size_t> (j)].dot (normals[i]) < std::cos (10.0 * M_PI / 180.0))
          flat[i] = false;
    }
  }

  double
  distance (const Eigen::Vector3f& p) const
  {
    pcl::PointXYZ q;
    q.getVector3fMap () = p;
    pcl::Indices nn (1);
    std::vector<float> d2 (1);
    if (!p.allFinite () || tree.nearestKSearch (q, 1, nn, d2) < 1)
      return std::numeric_limits<double>::quiet_NaN ();
    const std::size_t j = static_cast<std::size_t> (nn[0]);
    return std::abs (normals[j].dot (p - (*points)[j].getVector3fMap ()));
  }
};

nlohmann::ordered_json
rmsOf (const CleanSurface& clean, const pcl::PointCloud<pcl::PointXYZ>& cloud, const std::vector<double>& instance)
{
  double s_in = 0, s_out = 0, s_flat = 0;
  std::size_t n_in = 0, n_out = 0, n_flat = 0;
  std::map<int, std::pair<double, std::size_t>> per;
  for (std::size_t i = 0; i < cloud.size (); ++i) {
    const double d = clean.distance (cloud[i].getVector3fMap ());
    if (!std::isfinite (d))
      continue;
    if (instance[i] != 0) {
      if (clean.flat[i]) {
        s_flat += d * d;
        ++n_flat;
      }
      auto& e = per[static_cast<int> (instance[i])];
      e.first += d * d;
      ++e.second;
      s_in += d * d;
      ++n_in;
    }
    else {
      s_out += d * d;
      ++n_out;
    }
  }
  nlohmann::ordered_json v = nlohmann::ordered_json::object ();
  v["instances"] = n_in ? std::sqrt (s_in / n_in) : 0.0;
  v["background"] = n_out ? std::sqrt (s_out / n_out) : 0.0;
  v["instances_flat"] = n_flat ? std::sqrt (s_flat / n_flat) : 0.0;
  v["instances_feature"] = n_in > n_flat ? std::sqrt ((s_in - s_flat) / (n_in - n_flat)) : 0.0;
  nlohmann::ordered_json pi = nlohmann::ordered_json::array ();
  for (const auto& e : per)
    pi.push_back (std::sqrt (e.second.first / e.second.second));
  v["per_instance"] = pi;
  return v;
}

nlohmann::ordered_json
denoise (const std::vector<std::string>& pos, double radius)
{
  const std::string &noisy_path = pos[0], &out_path = pos[1], &prefix = pos[2];
  const pcl::PCLPointCloud2 noisy_blob = readBlob (noisy_path);
  const pcl::PCLPointCloud2 truth_blob = readBlob (prefix + ".pcd");
  const auto noisy = positions (noisy_blob, noisy_path);
  const auto denoised = positions (readBlob (out_path), out_path);
  CleanSurface clean;
  clean.points = positions (truth_blob, prefix + ".pcd");
  const auto instance = column (truth_blob, prefix + ".pcd", "instance");
  const auto nx = column (noisy_blob, noisy_path, "normal_x"), ny = column (noisy_blob, noisy_path, "normal_y"),
             nz = column (noisy_blob, noisy_path, "normal_z");
  if (noisy->size () != clean.points->size () || denoised->size () != noisy->size ())
    throw InputError (out_path, "row counts differ between the noisy, denoised and truth clouds");
  for (std::size_t i = 0; i < nx.size (); ++i)
    clean.normals.emplace_back (static_cast<float> (nx[i]), static_cast<float> (ny[i]), static_cast<float> (nz[i]));
  clean.tree.setInputCloud (clean.points);
  clean.markFlat ();

  nlohmann::ordered_json result = nlohmann::ordered_json::object ();
  result["radius"] = radius;
  result["before"] = rmsOf (clean, *noisy, instance);
  result["ours"] = rmsOf (clean, *denoised, instance);
  nlohmann::ordered_json mls_runs = nlohmann::ordered_json::array ();
  for (const double f : {1.0, 1.5, 2.0}) {
    pcl::MovingLeastSquares<pcl::PointXYZ, pcl::PointXYZ> mls;
    mls.setInputCloud (noisy);
    mls.setSearchMethod (pcl::make_shared<pcl::search::KdTree<pcl::PointXYZ>> ());
    mls.setSearchRadius (f * radius);
    mls.setPolynomialOrder (2);
    mls.setNumberOfThreads (0);
    pcl::PointCloud<pcl::PointXYZ> out;
    mls.process (out);
    // Points MLS could not fit keep their noisy position.
    pcl::PointCloud<pcl::PointXYZ> moved = *noisy;
    const auto corr = mls.getCorrespondingIndices ();
    for (std::size_t o = 0; o < out.size (); ++o)
      moved[static_cast<std::size_t> (corr->indices[o])] = out[o];
    nlohmann::ordered_json r = rmsOf (clean, moved, instance);
    r["radius_factor"] = f;
    mls_runs.push_back (r);
  }
  result["pcl_mls"] = mls_runs;
  return result;
}

nlohmann::ordered_json
complete (const std::vector<std::string>& pos, int depth)
{
  const std::string &input_path = pos[0], &out_path = pos[1], &prefix = pos[2];
  const pcl::PCLPointCloud2 input_blob = readBlob (input_path);
  const auto input = positions (input_blob, input_path);
  const auto completed = positions (readBlob (out_path), out_path);
  if (completed->size () < input->size ())
    throw InputError (out_path, "has fewer rows than " + input_path);
  const auto truth = positions (readBlob (prefix + ".pcd"), prefix + ".pcd");
  const auto hole = positions (readBlob (prefix + "_hole.pcd"), prefix + "_hole.pcd");
  const nlohmann::ordered_json scene = json::parseFile (prefix + ".json");
  const double diagonal = json::asNumber (json::at (scene, "bbox_diagonal"));
  const double tol = 0.01 * diagonal;

  auto surface = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>> (*truth);
  *surface += *hole;
  pcl::KdTreeFLANN<pcl::PointXYZ> surface_tree, hole_tree, input_tree;
  surface_tree.setInputCloud (surface);
  hole_tree.setInputCloud (hole);
  input_tree.setInputCloud (input);
  auto within = [] (const pcl::KdTreeFLANN<pcl::PointXYZ>& tree, const pcl::PointXYZ& p, double r) {
    pcl::Indices nn (1);
    std::vector<float> d2 (1);
    return tree.nearestKSearch (p, 1, nn, d2) > 0 && d2[0] <= r * r;
  };
  auto score = [&] (const pcl::PointCloud<pcl::PointXYZ>::Ptr& added) {
    nlohmann::ordered_json s = nlohmann::ordered_json::object ();
    s["added"] = added->size ();
    std::size_t precise = 0, elsewhere = 0, covered = 0;
    for (const auto& p : *added) {
      precise += within (surface_tree, p, tol);
      elsewhere += !within (hole_tree, p, tol);
    }
    if (!added->empty ()) {
      pcl::KdTreeFLANN<pcl::PointXYZ> added_tree;
      added_tree.setInputCloud (added);
      for (const auto& h : *hole)
        covered += within (added_tree, h, tol);
    }
    s["coverage"] = hole->empty () ? 0.0 : static_cast<double> (covered) / hole->size ();
    s["precision"] = added->empty () ? 0.0 : static_cast<double> (precise) / added->size ();
    s["elsewhere"] = elsewhere;
    return s;
  };
  auto ours = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
  ours->insert (ours->end (), completed->begin () + static_cast<long> (input->size ()), completed->end ());

  // pcl::Poisson of the input with its normals; its vertices away from the input fill holes.
  pcl::PointCloud<pcl::PointNormal>::Ptr with_normals (new pcl::PointCloud<pcl::PointNormal>);
  pcl::fromPCLPointCloud2 (input_blob, *with_normals);
  pcl::Poisson<pcl::PointNormal> poisson;
  poisson.setInputCloud (with_normals);
  poisson.setDepth (depth);
  pcl::PolygonMesh mesh;
  poisson.reconstruct (mesh);
  pcl::PointCloud<pcl::PointXYZ> vertices;
  pcl::fromPCLPointCloud2 (mesh.cloud, vertices);
  const ScaleInfo scale = computeScale (*with_normals);
  auto poisson_added = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
  for (const auto& v : vertices)
    if (!within (input_tree, v, 2.0 * scale.spacing))
      poisson_added->push_back (v);

  nlohmann::ordered_json result = nlohmann::ordered_json::object ();
  result["diagonal"] = diagonal;
  result["tolerance"] = tol;
  result["removed"] = hole->size ();
  result["ours"] = score (ours);
  nlohmann::ordered_json p = score (poisson_added);
  p["depth"] = depth;
  p["vertices"] = vertices.size ();
  result["pcl_poisson"] = p;
  return result;
}

} // namespace

int
main (int argc, char** argv)
{
  pcl::console::setVerbosityLevel (pcl::console::L_ERROR);
  return bench::runScoring (kUsage, [&] {
    if (argc < 2)
      throw Usage ("missing command");
    const std::string command = argv[1];
    std::vector<std::string> pos;
    std::string out;
    double radius = 0.0;
    int depth = 9;
    for (int i = 2; i < argc; ++i) {
      const std::string a = argv[i];
      auto value = [&] () -> std::string {
        if (i + 1 >= argc)
          throw Usage (a + " needs a value");
        return argv[++i];
      };
      if (a == "-o" || a == "--output")
        out = value ();
      else if (a == "--radius")
        radius = std::stod (value ());
      else if (a == "--depth")
        depth = std::stoi (value ());
      else if (!a.empty () && a[0] == '-')
        throw Usage ("unknown option " + a);
      else
        pos.push_back (a);
    }
    if (pos.size () != 3)
      throw Usage ("expected three files");
    nlohmann::ordered_json result;
    if (command == "denoise") {
      if (!(radius > 0.0))
        throw Usage ("denoise needs --radius R > 0");
      result = denoise (pos, radius);
    }
    else if (command == "complete")
      result = complete (pos, depth);
    else
      throw Usage ("unknown command " + command);
    const std::string text = json::dump (result) + "\n";
    std::cout << text;
    if (!out.empty ())
      std::ofstream (out) << text;
    return 0;
  });
}
