/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The parameters of SeededMatching, in a header of their own so that the pipeline's
 * Parameters can hold them without pulling in the matcher and PCL.
 */
#pragma once

#include <cmath>

namespace pcl_subsym
{

/** \brief Every tunable value of SeededMatching, the paper's matching rule as defaults. */
struct SeededMatchingParameters
{
  /** \brief A pattern edge matches a chord whose length is within this ratio of the
    * examples' mean (paper: 3). */
  float max_length_ratio = 3.0f;
  /** \brief ... and the angles between pattern edges at a shared point agree with the
    * examples' up to this (radians, paper: 10°), widened to twice the examples' own
    * spread where they disagree more. */
  float max_angle_difference = static_cast<float> (10.0 * M_PI / 180.0);
  /** \brief A match may miss at most this fraction of the pattern's points (it is then
    * partial); it needs at least 3 points. */
  double max_missing_fraction = 0.25;
  /** \brief Tie-break: cost = deviation + this × the rigid fit's rotation angle / π
    * (the same part matched in the examples' orientation wins over a rotated match of a
    * symmetric shape). */
  float rotation_preference = 0.05f;
  /** \brief How far a feature point may lie from the corner it stands for (absolute; the
    * non-maximum suppression radius makes it about half that radius). Widens the angle
    * tolerance of short pattern edges to 2 atan(this / length). 0 = exact points. */
  double position_tolerance = 0.0;
  /** \brief A feature point that fits some clicked type may stand for every type
    * (default true: the clicks of one example, like a window's four corners, are often
    * mirror images that the descriptor cannot tell apart); false = only its own types. */
  bool pool_types = true;
  /** \brief Candidates of the first pattern edge grown per anchor: those whose length
    * is nearest the pattern's (the growth's cost is this × the anchor's neighbours). */
  int first_edge_candidates = 12;
  /** \brief Matches kept per anchor for the region test (the best by completeness and
    * deviation, distinct point sets). */
  int matches_per_anchor = 4;
  /** \brief Check each match's region against the examples' (see SeededMatching). */
  bool verify_regions = true;
  /** \brief ... keeping a match whose region image correlates with the examples' mean
    * image at least this fraction of the examples' own agreement. */
  double min_region_correlation = 0.65;
  /** \brief ... but at least this correlation (when the examples' images disagree, as
    * when the clicks' order differs between them, their agreement vouches for nothing). */
  double min_region_correlation_floor = 0.2;
  /** \brief ... and at least Otsu's split of all matches' correlations (default true):
    * most matches are chance placements, the parts a second mode above them. */
  bool adaptive_threshold = true;
  /** \brief Before the test, move each match's corners (a shift in their plane and a
    * stretch along its axes) to where its region image correlates best with the
    * examples' (the feature points are only as precise as their suppression radius);
    * default false: on the facade it added false matches and no precision. */
  bool refine_regions = false;
  /** \brief After the selection, move every instance's corners (the other examples'
    * clicks included) to where the reference's neighbourhood of each corner fits the
    * surface by a rigid ICP (default true): feature points lie only within the
    * suppression radius of their corners, and the dense stages take the corners as
    * boundary constraints. */
  bool register_corners = true;
  /** \brief Realise an instance's outline edges as the reference's polylines mapped by
    * its corners (a rigid fit and an affine stretch in the corners' plane; default
    * true), where they run on the surface; else the dual's edge or a geodesic. */
  bool map_outlines = true;
  /** \brief After the corners, register the reference's whole part (its working points
    * around the corners) onto each instance by an affine point-to-plane ICP started from
    * the corners' map (default true); the instance's corners and outline then follow
    * that map. */
  bool register_parts = true;

  /** \brief The values a configuration file sets, in the "seeds" group of Parameters:
    * v (JSON name, value, min, max, one-line meaning), see Parameters::forEach. The
    * length ratio and the angle tolerance are the matching group's; position_tolerance is
    * set from the suppression radius. */
  template <typename Self, typename Visitor>
  static void
  visit (Self& s, Visitor&& v)
  {
    v ("max_missing_fraction", s.max_missing_fraction, 0, 1,
       "a match may miss at most this fraction of the clicked pattern's points (then it is partial)");
    v ("min_region_correlation", s.min_region_correlation, -1, 1,
       "a match's region image must correlate with the examples' mean at least this fraction of their own agreement");
    v ("refine", s.refine_regions, 0, 1,
       "move each match's corners (shift and stretch in their plane) to where its region correlates best");
    v ("register_corners", s.register_corners, 0, 1,
       "move every instance's corners to where the reference's neighbourhood of each corner fits the surface (rigid "
       "ICP)");
    v ("map_outlines", s.map_outlines, 0, 1,
       "an instance's outline edges are the reference's mapped by its corners (rigid fit, affine stretch in their "
       "plane)");
    v ("register_parts", s.register_parts, 0, 1,
       "register the reference's whole part onto each instance (affine point-to-plane ICP from the corners' map)");
  }
};

} // namespace pcl_subsym
