/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Stage 5 of the semi-supervised mode (Berner et al. 2011, §4.3): the clicked examples'
 * pattern matched on the seeded feature graph.
 */
#pragma once

#include <pcl_subsym/features/seeded_graph.h>
#include <pcl_subsym/matching/graph_matching.h>
#include <pcl_subsym/matching/seeded_matching_parameters.h>

#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace pcl_subsym
{

/** \brief What SeededMatching::compute produces. */
struct SeededMatchingResult
{
  /** \brief One group: the first example is the reference, the other examples and the
    * matches are its instances (complete first). Empty when nothing matched, not even the
    * examples' pattern (which the pipeline reports as an error of the clicks). */
  GraphMatchingResult matches;
  /** \brief The pattern's graph edges: pairs of clicked types (k, l). */
  std::vector<std::pair<int, int>> pattern;
  /** \brief instance_nodes[i][k]: the graph node of type k of instance i (the reference
    * first, in the group's order), -1 where a partial match misses it. */
  std::vector<std::vector<int>> instance_nodes;
  /** \brief Anchors tried, matches found, and matches whose region the verification
    * rejected, before the overlap resolution. */
  int anchors = 0;
  int matches_found = 0;
  int regions_rejected = 0;
  /** \brief Instances whose corners the registration moved. */
  int corners_registered = 0;
  /** \brief Instances whose whole part the affine registration placed. */
  int parts_registered = 0;
  /** \brief Outline edges realised as the reference's mapped polylines. */
  int outlines_mapped = 0;
  /** \brief The examples' own agreement: the smallest correlation of an example's region
    * image with the mean of the others'. */
  double example_correlation = 0.0;
  /** \brief The region correlation a match needed. */
  double region_threshold = 0.0;
};

/** \brief SeededMatching finds every other instance of the clicked examples' pattern.
  *
  * **Pattern.** The k-th clicks of the examples are one feature type. Every two types
  * constrain a match (a few points fix a shape only together): each pair has the
  * examples' mean chord length, and each two pairs at a type the examples' mean signed
  * angle in the tangent plane (the sign from the normal at the pattern's scale, oriented
  * like the first example's). The pattern's graph edges are the outline of the clicks
  * (their convex hull in the first example's plane, in order), with points inside it
  * joined by their shortest link: the part's boundary, which the dense stage pins.
  *
  * **Matching** (the paper's greedy rule, seeded by the clicks): from every feature point
  * that fits the first type (an anchor), the pattern's spanning tree is walked breadth
  * first; each next type takes, among the feature points that fit it, lie within the
  * length ratio of the pattern edge and agree in angle with every already placed
  * pattern edge at both ends (the loop topology: closing edges are checked the same
  * way), the one with the smallest deviation |ln l/L| + Σ|Δangle|. The first tree
  * edge tries the first_edge_candidates nearest the pattern's length. A type without a candidate stays missing, with the
  * subtree behind it. The paper joins feature points by the dual triangulation and
  * matches that graph; the dual of a regular arrangement is not unique (the corners of a
  * rectangle are co-circular, so each window gets an arbitrary diagonal), so the
  * pattern's own edges are matched on the feature points, and realised as graph edges
  * afterwards (the dual's edge where it has one, else a geodesic path).
  *
  * **Region verification** (not in the paper, whose user tunes σ_descr until false
  * positives vanish): a match's corners fix a frame (their plane, its first pattern
  * edge) and a box, and the surface in the box must look like the examples'. The region
  * image is an 8 × 8 grid over the box grown by a quarter of its size on every side (the
  * surroundings tell a whole instance from one shifted by half of it): per cell, the
  * working points' occupancy (count over the image's mean; a window hole is empty) and
  * their mean height over the corners' plane (over the shortest pattern edge). Images
  * are compared by normalised cross-correlation, per channel, so a size or depth scale
  * between instances does not count. A match is kept when its image correlates with the
  * examples' mean image at least min_region_correlation × the examples' own agreement
  * (each example against the mean of the others); a featureless wall correlates with
  * nothing.
  *
  * **Selection.** The examples first, then matches by completeness and region
  * correlation; a match sharing a feature point with one already taken is dropped.
  *
  * Modifies the graph of the SeededGraphResult it is given (adds the pattern edges the
  * dual lacks); not thread-safe.
  * \note Berner et al. 2011, §4.3.
  */
class SeededMatching
{
public:
  using Ptr = std::shared_ptr<SeededMatching>;
  using ConstPtr = std::shared_ptr<const SeededMatching>;

  SeededMatching () : name_ ("SeededMatching") {}

  /** \brief The seeded graph (modified: pattern edges are added) and the builder that
    * made it (for geodesic paths). Both must outlive compute. */
  void
  setInput (SeededGraphResult* graph, const SeededFeatureGraph* builder)
  {
    graph_ = graph;
    builder_ = builder;
  }
  void
  setParameters (const SeededMatchingParameters& p)
  {
    params_ = p;
  }
  const SeededMatchingParameters&
  getParameters () const
  {
    return params_;
  }

  /** \brief Match the pattern.
    * \param[out] result the group (cleared first)
    * \return false (PCL_ERROR) on missing or inconsistent input. */
  bool
  compute (SeededMatchingResult& result);

  const std::string&
  getClassName () const
  {
    return name_;
  }

private:
  SeededGraphResult* graph_ = nullptr;
  const SeededFeatureGraph* builder_ = nullptr;
  SeededMatchingParameters params_;
  std::string name_;
};

} // namespace pcl_subsym
