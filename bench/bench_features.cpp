/*
 * pcl_subsym_bench_features CLOUD [--repeat N]
 *
 * The features stage (signed curvature + creases + graph, as pcl_subsym_features runs
 * it) against PCL's own estimators on the same cloud and neighbourhood radius:
 * pcl::NormalEstimationOMP and pcl::PrincipalCurvaturesEstimation (unsigned curvature
 * from normal variation). Prints one JSON object: best-of-N wall seconds per part and
 * the ratios. The target: features / principal_curvatures <= 3. Ours runs on all
 * cores and, for a like-for-like figure against the serial PrincipalCurvaturesEstimation,
 * on one thread too.
 */
#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/pipeline/pipeline.h>
#include <pcl_subsym/io/json_util.h>

#include <nlohmann/json.hpp>

#include <pcl/console/print.h>
#include <pcl/console/time.h>
#include <pcl/features/normal_3d_omp.h>
#include <pcl/features/principal_curvatures.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <cstdlib>
#include <iostream>
#include <string>

int
main (int argc, char** argv)
{
  if (argc < 2) {
    std::cerr << "usage: pcl_subsym_bench_features CLOUD [--repeat N]" << std::endl;
    return 2;
  }
  pcl::console::setVerbosityLevel (pcl::console::L_ALWAYS);
  int repeat = 3;
  if (argc >= 4 && std::string (argv[2]) == "--repeat")
    repeat = std::max (1, std::atoi (argv[3]));
  try {
    const pcl_subsym::LoadedCloud in = pcl_subsym::loadCloud (argv[1]);
    const pcl_subsym::Parameters params;
    const double radius = params.curvature.radius_spacing * in.scale.spacing;

    pcl_subsym::Parameters single = params;
    single.general.threads = 1;
    double ours1 = 1e30;
    double ours = 1e30, curvature = 1e30, creases = 1e30, graph = 1e30, normals = 1e30, principal = 1e30;
    std::size_t edges = 0;
    for (int r = 0; r < repeat; ++r) {
      pcl_subsym::Pipeline pipeline (params);
      pcl::console::TicToc t;
      t.tic ();
      const auto features = pipeline.computeFeatures (in);
      ours = std::min (ours, t.toc () / 1000.0);
      edges = features.graph.edges.size ();
      for (const auto& s : pipeline.timings ()) {
        if (s.first == "curvature")
          curvature = std::min (curvature, s.second);
        else if (s.first == "creases")
          creases = std::min (creases, s.second);
        else if (s.first == "graph")
          graph = std::min (graph, s.second);
      }

      {
        // PrincipalCurvaturesEstimation has no OpenMP variant: also time ours on one thread.
        pcl_subsym::Pipeline serial (single);
        t.tic ();
        serial.computeFeatures (in);
        ours1 = std::min (ours1, t.toc () / 1000.0);
      }

      // Yardsticks: same cloud, same radius, same thread count, a fresh kd-tree each.
      pcl::search::KdTree<pcl::PointNormal>::Ptr tree (new pcl::search::KdTree<pcl::PointNormal>);
      pcl::NormalEstimationOMP<pcl::PointNormal, pcl::Normal> ne;
      pcl::PointCloud<pcl::Normal> nout;
      ne.setInputCloud (in.cloud);
      ne.setSearchMethod (tree);
      ne.setRadiusSearch (radius);
      t.tic ();
      ne.compute (nout);
      normals = std::min (normals, t.toc () / 1000.0);

      pcl::search::KdTree<pcl::PointNormal>::Ptr tree2 (new pcl::search::KdTree<pcl::PointNormal>);
      pcl::PrincipalCurvaturesEstimation<pcl::PointNormal, pcl::PointNormal, pcl::PrincipalCurvatures> pc;
      pcl::PointCloud<pcl::PrincipalCurvatures> pout;
      pc.setInputCloud (in.cloud);
      pc.setInputNormals (in.cloud);
      pc.setSearchMethod (tree2);
      pc.setRadiusSearch (radius);
      t.tic ();
      pc.compute (pout);
      principal = std::min (principal, t.toc () / 1000.0);
    }
    nlohmann::ordered_json out = nlohmann::ordered_json::object ();
    out["points"] = in.cloud->size ();
    out["radius"] = radius;
    out["graph_edges"] = edges;
    out["features_s"] = ours;
    out["features_1thread_s"] = ours1;
    out["curvature_s"] = curvature;
    out["creases_s"] = creases;
    out["graph_s"] = graph;
    out["pcl_normal_estimation_omp_s"] = normals;
    out["pcl_principal_curvatures_s"] = principal;
    out["ratio_features_to_pcl_principal_curvatures"] = ours / principal;
    out["ratio_features_1thread_to_pcl_principal_curvatures"] = ours1 / principal;
    out["ratio_features_to_pcl_normals_omp"] = ours / normals;
    std::cout << pcl_subsym::json::dump (out, -1) << std::endl;
  }
  catch (const std::exception& e) {
    std::cerr << "error: " << e.what () << std::endl;
    return 2;
  }
  return 0;
}
