/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The semi-supervised mode's stages (Berner et al. 2011, §4.3): the seeded feature graph
 * and the match of the clicked pattern (see Pipeline::computeSeeded).
 */
#include <pcl_subsym/error.h>
#include <pcl_subsym/features/seeded_graph.h>
#include <pcl_subsym/matching/seeded_matching.h>
#include <pcl_subsym/pipeline/pipeline.h>
#include <pcl_subsym/order_statistics.h>

#include "pipeline_detail.h"

#include <pcl/console/time.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace pcl_subsym
{

SeededFeatures
Pipeline::computeSeeded (const LoadedCloud& input, const Features& features,
                         const std::vector<std::vector<int>>& clicks)
{
  using detail::seconds;
  SeededFeatures out;
  out.features = features;
  pcl::console::TicToc clock;
  clock.tic ();
  const Parameters::Seeds& ps = params_.seeds;
  const double spacing = input.scale.spacing;

  // R from the examples' size: the shortest distance between two clicks of one example,
  // the median over the examples.
  std::vector<double> shortest;
  for (const auto& ex : clicks) {
    double d = std::numeric_limits<double>::infinity ();
    for (std::size_t a = 0; a < ex.size (); ++a)
      for (std::size_t b = a + 1; b < ex.size (); ++b)
        d = std::min (d,
                      static_cast<double> (
                          ((*input.cloud)[ex[a]].getVector3fMap () - (*input.cloud)[ex[b]].getVector3fMap ()).norm ()));
    shortest.push_back (d);
  }
  const double size = upperMedian (shortest);
  out.descriptor_radius = std::max (ps.descriptor_radius_fraction * size, ps.min_descriptor_radius_spacing * spacing);
  out.sample_spacing = ps.sample_spacing_fraction * out.descriptor_radius;
  if (out.sample_spacing < spacing)
    out.sample_spacing = 0.0;

  SeededGraphParameters gp = ps.graph;
  gp.descriptor_radius = out.descriptor_radius;
  gp.sample_spacing = out.sample_spacing;
  gp.click_radius = ps.click_radius_fraction * out.descriptor_radius;
  gp.suppression_radius = ps.suppression_fraction * out.descriptor_radius;
  gp.threads = params_.general.threads;
  SeededFeatureGraph builder;
  builder.setInputCloud (input.cloud);
  builder.setSeeds (clicks);
  builder.setParameters (gp);
  SeededGraphResult seeded;
  if (!builder.compute (seeded))
    throw StageError ("the seeded feature graph failed");
  out.samples = seeded.samples;
  out.candidates = seeded.candidates;
  out.feature_points = seeded.graph.nodes.size ();
  out.sigma = seeded.sigma;
  timings_.emplace_back ("seeded_graph", clock.toc () / 1000.0);
  {
    std::ostringstream msg;
    msg << "descriptor radius " << out.descriptor_radius << " (" << out.descriptor_radius / spacing << " spacings), "
        << out.samples << " working points, " << out.candidates << " candidates, " << out.feature_points
        << " feature points, " << seeded.graph.edges.size () << " dual edges, sigma_descr";
    for (const double s : out.sigma)
      msg << " " << s;
    msg << ", " << seconds (timings_.back ().second);
    report ("seeded_graph", msg.str ());
  }

  clock.tic ();
  SeededMatchingParameters mp = ps.matching;
  mp.max_length_ratio = static_cast<float> (params_.matching.max_length_ratio);
  mp.max_angle_difference = static_cast<float> (params_.matching.max_angle_difference_deg * M_PI / 180.0);
  mp.position_tolerance = 0.5 * gp.suppression_radius;
  SeededMatching matching;
  matching.setInput (&seeded, &builder);
  matching.setParameters (mp);
  SeededMatchingResult matched;
  if (!matching.compute (matched))
    throw StageError ("the seeded matching failed");
  out.pattern = matched.pattern;
  out.anchors = matched.anchors;
  out.matches_found = matched.matches_found;
  out.matches = matched.matches;
  out.features.graph = std::move (seeded.graph);
  timings_.emplace_back ("seeded_matching", clock.toc () / 1000.0);
  {
    std::ostringstream msg;
    msg << out.pattern.size () << " pattern edges, " << out.anchors << " anchors, " << out.matches_found << " matches, "
        << matched.regions_rejected << " rejected by their regions (examples' own correlation "
        << matched.example_correlation << ", threshold " << matched.region_threshold << "), ";
    if (out.matches.groups.empty ())
      msg << "no group";
    else {
      const auto& g = out.matches.groups.front ();
      msg << g.instances.size () + 1 << " instances (" << g.num_complete << " complete, corners of "
          << matched.corners_registered << " and parts of " << matched.parts_registered << " registered, "
          << matched.outlines_mapped << " outline edges mapped)";
    }
    msg << ", " << seconds (timings_.back ().second);
    report ("seeded_matching", msg.str ());
  }
  return out;
}

} // namespace pcl_subsym
