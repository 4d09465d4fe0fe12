/*
 * pcl_subsym_bench_poisson [--points N] [--noise F] [--seed S] [--repeat R] [--threads T]
 *
 * Stage 1 (PoissonResampling: pcl::Poisson + trimming + vertex normals + the
 * input → vertex map) against pcl::Poisson alone on the same cloud, depth, samples per
 * node, point weight and threads — the work of PCL's `pcl_poisson_reconstruction` tool
 * (Poisson::reconstruct into a pcl::PolygonMesh). The cloud is the synthetic facade
 * (default 100k points, noise 0.2 % of the longest side) with its exact normals.
 * Also reports the mesh's accuracy: RMS distance of the kept vertices and of the noisy
 * input points to a dense clean sampling (1M points) of the same surface.
 * --threads T sets both our passes' and pcl::Poisson's threads (default 0 = all cores
 * for both; the library's default runs pcl::Poisson on one thread).
 * Prints one JSON object; times are best-of-R wall seconds.
 */
#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/surface/poisson_resampling.h>
#include <pcl_subsym/synth/scenes.h>

#include <nlohmann/json.hpp>

#include <pcl/PolygonMesh.h>
#include <pcl/console/print.h>
#include <pcl/console/time.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/surface/poisson.h>

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <string>

namespace
{
double
rmsTo (const pcl::PointCloud<pcl::PointNormal>& q, const pcl::PointCloud<pcl::PointNormal>::ConstPtr& ref)
{
  pcl::KdTreeFLANN<pcl::PointNormal> tree;
  tree.setInputCloud (ref);
  std::vector<int> idx (1);
  std::vector<float> d2 (1);
  double sum = 0.0;
  for (const auto& p : q) {
    tree.nearestKSearch (p, 1, idx, d2);
    sum += d2[0];
  }
  return std::sqrt (sum / std::max<std::size_t> (1, q.size ()));
}
} // namespace

int
main (int argc, char** argv)
{
  pcl::console::setVerbosityLevel (pcl::console::L_ALWAYS);
  long long points = 100000;
  double noise = 0.002;
  long long seed = 1;
  int repeat = 3, threads = 0;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--points")
      points = std::atoll (argv[i + 1]);
    else if (a == "--noise")
      noise = std::atof (argv[i + 1]);
    else if (a == "--seed")
      seed = std::atoll (argv[i + 1]);
    else if (a == "--repeat")
      repeat = std::max (1, std::atoi (argv[i + 1]));
    else if (a == "--threads")
      threads = std::max (0, std::atoi (argv[i + 1]));
    else {
      std::cerr << "usage: pcl_subsym_bench_poisson [--points N] [--noise F] [--seed S] [--repeat R] [--threads T]"
                << std::endl;
      return 2;
    }
  }
  try {
    pcl_subsym::synth::SceneOptions o;
    o.scene = "facade";
    o.num_points = points;
    o.noise = noise;
    o.seed = static_cast<std::uint64_t> (seed);
    const pcl_subsym::synth::Scene scene = pcl_subsym::synth::generateScene (o);
    const pcl::PointCloud<pcl::PointNormal>::Ptr cloud (new pcl::PointCloud<pcl::PointNormal> (scene.cloud));
    const int nthreads = threads > 0 ? threads : omp_get_num_procs ();

    pcl::console::TicToc t;
    double ours = 1e30, poisson_only = 1e30;
    pcl_subsym::PoissonResampling pr;
    pcl::PointCloud<pcl::PointNormal> vertices;
    std::vector<pcl::Vertices> faces;
    std::vector<int> nearest;
    std::size_t pcl_vertices = 0, pcl_faces = 0;
    for (int r = 0; r < repeat; ++r) {
      pr.setInputCloud (cloud);
      pr.setNumberOfThreads (threads);
      pr.setPoissonThreads (threads);
      t.tic ();
      pr.compute (vertices, faces, nearest);
      ours = std::min (ours, t.toc () / 1000.0);
      if (vertices.empty ())
        throw std::runtime_error ("PoissonResampling failed");

      // The yardstick: what pcl_poisson_reconstruction does, at the same settings.
      pcl::Poisson<pcl::PointNormal> poisson;
      poisson.setInputCloud (cloud);
      poisson.setDepth (pr.getUsedDepth ());
      poisson.setMinDepth (std::min (5, pr.getUsedDepth ()));
      poisson.setSolverDivide (std::min (8, pr.getUsedDepth ()));
      poisson.setIsoDivide (std::min (8, pr.getUsedDepth ()));
      poisson.setSamplesPerNode (pr.getSamplesPerNode ());
      poisson.setPointWeight (pr.getPointWeight ());
      poisson.setThreads (nthreads);
      pcl::PolygonMesh mesh;
      t.tic ();
      poisson.reconstruct (mesh);
      poisson_only = std::min (poisson_only, t.toc () / 1000.0);
      pcl_vertices = static_cast<std::size_t> (mesh.cloud.width) * mesh.cloud.height;
      pcl_faces = mesh.polygons.size ();
    }

    o.num_points = 1000000;
    o.noise = 0.0;
    const pcl_subsym::synth::Scene dense = pcl_subsym::synth::generateScene (o);
    const pcl::PointCloud<pcl::PointNormal>::ConstPtr clean (new pcl::PointCloud<pcl::PointNormal> (dense.cloud));
    const double input_rms = rmsTo (*cloud, clean), mesh_rms = rmsTo (vertices, clean);

    nlohmann::ordered_json out = nlohmann::ordered_json::object ();
    out["scene"] = "facade";
    out["points"] = cloud->size ();
    out["noise"] = noise;
    out["noise_sigma"] = scene.noise_sigma;
    out["threads"] = nthreads;
    out["spacing"] = pr.getUsedSpacing ();
    out["depth"] = pr.getUsedDepth ();
    out["samples_per_node"] = pr.getSamplesPerNode ();
    out["point_weight"] = pr.getPointWeight ();
    out["trim_distance"] = pr.getUsedTrimDistance ();
    out["poisson_vertices"] = pr.getNumPoissonVertices ();
    out["kept_vertices"] = vertices.size ();
    out["kept_faces"] = faces.size ();
    out["pcl_poisson_vertices"] = pcl_vertices;
    out["pcl_poisson_faces"] = pcl_faces;
    out["poisson_resampling_s"] = ours;
    out["pcl_poisson_s"] = poisson_only;
    out["ratio_resampling_to_pcl_poisson"] = ours / poisson_only;
    out["input_rms_to_clean"] = input_rms;
    out["mesh_rms_to_clean"] = mesh_rms;
    out["ratio_mesh_rms_to_input_rms"] = mesh_rms / input_rms;
    std::cout << pcl_subsym::json::dump (out, -1) << std::endl;
  }
  catch (const std::exception& e) {
    std::cerr << "error: " << e.what () << std::endl;
    return 2;
  }
  return 0;
}
