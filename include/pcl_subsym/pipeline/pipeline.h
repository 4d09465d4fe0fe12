/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The orchestrating class: runs the stages of SPEC.md in order with the values of a
 * Parameters set resolved against the input's scale, timing each stage. Every stage is
 * also usable alone through its own class; this is the one place where the tools'
 * scale-relative parameters become those classes' absolute settings.
 */
#pragma once

#include <pcl_subsym/features/feature_graph.h>
#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/pipeline/parameters.h>
#include <pcl_subsym/point_types.h>

#include <pcl/PointIndices.h>

#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace pcl_subsym
{

/** \brief Wall time per stage, in the order the stages ran (seconds). */
using StageTimings = std::vector<std::pair<std::string, double>>;

/** \brief What the feature stages (2–4) produce. */
struct FeatureResult
{
  /** \brief Signed curvature per analysis point (NaN where the fit failed). */
  pcl::PointCloud<SignedCurvature>::Ptr curvature;
  /** \brief The thinned crease lines (analysis-cloud indices) and their kinds. */
  std::vector<pcl::PointIndices> lines;
  std::vector<int> line_kinds;
  /** \brief The thinned points as a graph (input of the feature graph). */
  CreaseSkeleton::ConstPtr skeleton;
  /** \brief The feature graph. */
  FeatureGraph graph;
  /** \brief Absolute values in force: fit radius, |kmax| threshold, graph radius,
    * minimum edge length. */
  double curvature_radius = 0.0;
  double crease_threshold = 0.0;
  double neighbour_radius = 0.0;
  double min_edge_length = 0.0;
};

/** \brief Runs the pipeline's stages on a loaded cloud.
  *
  * Holds a copy of the parameters; not thread-safe (one run at a time per object).
  * Progress messages go to the callback set with setProgress (the tools print them
  * with -v).
  */
class Pipeline
{
public:
  explicit Pipeline (const Parameters& params = Parameters ());

  /** \brief Progress callback: (stage, message). */
  void
  setProgress (std::function<void (const std::string&, const std::string&)> progress)
  {
    progress_ = std::move (progress);
  }

  /** \brief Stages 2–4: signed curvature (radius = curvature.radius_spacing × spacing),
    * crease segmentation (threshold creases.threshold / diagonal, or automatic; graph
    * radius creases.neighbour_radius_spacing × spacing), feature graph (spurs shorter
    * than graph.min_edge_length_radii × that radius pruned).
    * \note Berner et al. 2011, §4.1 */
  FeatureResult
  computeFeatures (const LoadedCloud& input);

  /** \brief Stage times of the runs so far, in order. */
  const StageTimings&
  timings () const
  {
    return timings_;
  }

  const Parameters&
  parameters () const
  {
    return params_;
  }

private:
  void
  report (const std::string& stage, const std::string& message) const;

  Parameters params_;
  StageTimings timings_;
  std::function<void (const std::string&, const std::string&)> progress_;
};

} // namespace pcl_subsym
