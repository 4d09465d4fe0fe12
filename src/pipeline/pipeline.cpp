#include <pcl_subsym/features/crease_segmentation.h>
#include <pcl_subsym/features/signed_curvature.h>
#include <pcl_subsym/pipeline/pipeline.h>

#include <pcl/console/time.h>
#include <pcl/search/kdtree.h>

#include <sstream>

namespace pcl_subsym
{

Pipeline::Pipeline (const Parameters& params) : params_ (params) { params_.validate (); }

void
Pipeline::report (const std::string& stage, const std::string& message) const
{
  if (progress_)
    progress_ (stage, message);
}

FeatureResult
Pipeline::computeFeatures (const LoadedCloud& input)
{
  FeatureResult r;
  const auto& cloud = input.cloud;
  const double spacing = input.scale.spacing, diagonal = input.scale.diagonal;
  const unsigned threads = static_cast<unsigned> (params_.general.threads);
  pcl::console::TicToc clock;

  clock.tic ();
  pcl::search::KdTree<pcl::PointNormal>::Ptr tree (new pcl::search::KdTree<pcl::PointNormal>);
  tree->setInputCloud (cloud);
  r.curvature_radius = params_.curvature.radius_spacing * spacing;
  SignedCurvatureEstimation<pcl::PointNormal, pcl::PointNormal> curvature (threads);
  curvature.setInputCloud (cloud);
  curvature.setInputNormals (cloud);
  curvature.setSearchMethod (tree);
  curvature.setRadiusSearch (r.curvature_radius);
  r.curvature.reset (new pcl::PointCloud<SignedCurvature>);
  curvature.compute (*r.curvature);
  timings_.emplace_back ("curvature", clock.toc () / 1000.0);
  {
    std::size_t valid = 0;
    for (const auto& c : *r.curvature)
      valid += std::isfinite (c.kmax);
    std::ostringstream msg;
    msg << valid << " of " << r.curvature->size () << " points, radius " << r.curvature_radius << ", "
        << timings_.back ().second << " s";
    report ("curvature", msg.str ());
  }

  clock.tic ();
  r.neighbour_radius = params_.creases.neighbour_radius_spacing * spacing;
  CreaseSegmentation<pcl::PointNormal, pcl::PointNormal> creases;
  creases.setInputCloud (cloud);
  creases.setInputNormals (cloud);
  creases.setInputCurvature (r.curvature);
  creases.setSearchMethod (tree);
  creases.setRadius (r.neighbour_radius);
  creases.setNumberOfThreads (threads);
  if (!input.polygons.empty ())
    creases.setInputPolygons (input.polygons);
  if (params_.creases.threshold > 0.0)
    creases.setCurvatureThreshold (static_cast<float> (params_.creases.threshold / diagonal));
  creases.extract (r.lines);
  r.line_kinds = creases.getLineKinds ();
  r.skeleton = creases.getSkeleton ();
  r.crease_threshold = creases.getUsedCurvatureThreshold ();
  timings_.emplace_back ("creases", clock.toc () / 1000.0);
  {
    std::ostringstream msg;
    msg << r.lines.size () << " lines, " << (r.skeleton ? r.skeleton->size () : 0) << " points, |kmax| >= "
        << r.crease_threshold << (params_.creases.threshold > 0.0 ? "" : " (automatic)") << ", "
        << timings_.back ().second << " s";
    report ("creases", msg.str ());
  }

  clock.tic ();
  if (r.skeleton && !r.skeleton->empty ()) {
    FeatureGraphExtraction extraction;
    extraction.setInputSkeleton (r.skeleton);
    extraction.setMinEdgeLength (static_cast<float> (params_.graph.min_edge_length_radii * r.neighbour_radius));
    extraction.compute (r.graph);
    r.min_edge_length = extraction.getUsedMinEdgeLength ();
  }
  timings_.emplace_back ("graph", clock.toc () / 1000.0);
  {
    std::ostringstream msg;
    msg << r.graph.nodes.size () << " nodes, " << r.graph.edges.size () << " edges, " << timings_.back ().second
        << " s";
    report ("graph", msg.str ());
  }
  return r;
}

} // namespace pcl_subsym
