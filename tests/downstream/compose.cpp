// The discrete detection composed by hand from the installed classes, as a PCL user would
// put them in a pipeline of their own, without pcl_subsym::Pipeline:
//   loadCloud → SignedCurvatureEstimation → CreaseSegmentation → FeatureGraphExtraction →
//   GraphMatching → computeArcLengthSamples → alignToReferenceSymmetries → SubspaceModel.
// The relative settings are the documented defaults (pcl_subsym::Parameters, the README's
// parameter table), turned into lengths by the cloud's spacing. Prints one line per group,
// "group G: C complete, dimension D", for run.sh to compare with pcl_subsym_detect's
// report.json on the same cloud.
#include <pcl_subsym/features/crease_segmentation.h>
#include <pcl_subsym/features/feature_graph.h>
#include <pcl_subsym/features/signed_curvature.h>
#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/matching/graph_matching.h>
#include <pcl_subsym/pipeline/parameters.h>
#include <pcl_subsym/subspace/discrete_samples.h>
#include <pcl_subsym/subspace/subspace_model.h>

#include <pcl/search/kdtree.h>

#include <cmath>
#include <iostream>
#include <memory>

int
main (int argc, char** argv)
{
  if (argc != 2) {
    std::cerr << "usage: compose CLOUD.pcd" << std::endl;
    return (2);
  }
  const pcl_subsym::Parameters p; // the defaults
  const pcl_subsym::LoadedCloud in = pcl_subsym::loadCloud (argv[1]);
  const double spacing = in.scale.spacing;
  const auto& cloud = in.cloud;

  pcl::search::KdTree<pcl::PointNormal>::Ptr tree (new pcl::search::KdTree<pcl::PointNormal>);
  tree->setInputCloud (cloud);
  const double curvature_radius = p.curvature.radius_spacing * spacing;
  pcl_subsym::SignedCurvatureEstimation<pcl::PointNormal, pcl::PointNormal> curvature;
  curvature.setInputCloud (cloud);
  curvature.setInputNormals (cloud);
  curvature.setSearchMethod (tree);
  curvature.setRadiusSearch (curvature_radius);
  pcl::PointCloud<pcl_subsym::SignedCurvature>::Ptr k (new pcl::PointCloud<pcl_subsym::SignedCurvature>);
  curvature.compute (*k);

  const double neighbour_radius = p.creases.neighbour_radius_spacing * spacing;
  pcl_subsym::CreaseSegmentation<pcl::PointNormal, pcl::PointNormal> creases;
  creases.setInputCloud (cloud);
  creases.setInputNormals (cloud);
  creases.setInputCurvature (k);
  creases.setSearchMethod (tree);
  creases.setRadius (neighbour_radius);
  creases.setHysteresisRatio (static_cast<float> (p.creases.hysteresis));
  creases.setTracing (p.creases.tracing);
  std::vector<pcl::PointIndices> lines;
  creases.extract (lines);

  pcl_subsym::FeatureGraph graph;
  pcl_subsym::FeatureGraphExtraction extraction;
  extraction.setInputSkeleton (creases.getSkeleton ());
  extraction.setMinEdgeLength (static_cast<float> (p.graph.min_edge_length_radii * neighbour_radius));
  extraction.setResolution (static_cast<float> (curvature_radius));
  extraction.setBridgeLength (static_cast<float> (p.graph.bridge_length_fit_radii * curvature_radius));
  extraction.setStepMergeDistance (static_cast<float> (p.graph.step_merge_fit_radii * curvature_radius));
  extraction.setCornerAngle (static_cast<float> (p.graph.corner_angle_deg * M_PI / 180.0));
  extraction.compute (graph);

  pcl_subsym::GraphMatching matching; // the paper's rules, the defaults
  matching.setInputGraph (std::make_shared<const pcl_subsym::FeatureGraph> (graph));
  pcl_subsym::GraphMatchingResult matches;
  if (!matching.compute (matches))
    return (1);

  pcl_subsym::ArcLengthParameters arc;
  arc.include_partial = true;
  // Turning is ignored where a crease hooks into its node's corner: over the curvature fit.
  arc.turning.end_margin = 2.0 * curvature_radius;
  int id = 0;
  for (const auto& group : matches.groups) {
    pcl_subsym::ArcLengthSamples samples;
    if (!pcl_subsym::computeArcLengthSamples (graph, group, arc, samples))
      return (1);
    pcl_subsym::alignToReferenceSymmetries (graph, group, samples, matching.getParameters ().max_length_ratio);
    pcl_subsym::SubspaceModel::ShapeList complete;
    for (std::size_t s = 0; s < samples.shapes.size (); ++s) {
      const int gi = samples.instances[s];
      if ((gi < 0 || group.instances[gi].complete) && samples.shapes[s].allFinite ())
        complete.push_back (samples.shapes[s]);
    }
    pcl_subsym::SubspaceModel model;
    if (complete.size () < 2 || !model.build (complete))
      continue;
    std::cout << "group " << id++ << ": " << complete.size () << " complete, dimension " << model.getDimension ()
              << std::endl;
  }
  return (0);
}
