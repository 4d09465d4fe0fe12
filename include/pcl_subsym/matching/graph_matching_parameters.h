/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The parameters of GraphMatching, in a header of their own so that the pipeline's
 * Parameters can hold them without pulling in the matcher and PCL.
 */
#pragma once

#include <cstdint>
#include <limits>

namespace pcl_subsym
{

/** \brief Every tunable value of GraphMatching, with the paper's values as defaults
  * (Open3D-style parameter struct; GraphMatching also has a setter per value).
  * Angles are in degrees; lengths are ratios, so nothing depends on the model's units.
  * Parameters holds one as its "matching" group, so these defaults are the pipeline's.
  * \note Berner et al. 2011, §4.1 ("Pairwise graph matching", "Multiple instances").
  */
struct GraphMatchingParameters
{
  /** \brief Two edges (or chains) match only if max(l, l') / min(l, l') ≤ this
    * (paper: 3). */
  double max_length_ratio = 3.0;
  /** \brief ... and their mean signed crease curvatures have the same sign and
    * max(|k|, |k'|) / min(|k|, |k'|) ≤ this (paper: 3). */
  double max_curvature_factor = 3.0;
  /** \brief Curvatures with |k| ≤ this count as zero: two such edges match each other
    * (and nothing else) in curvature. Default 0 (only exact zeros). */
  float zero_curvature = 0.0f;
  /** \brief ... and the degrees of corresponding end nodes differ by at most this
    * (paper: ±1). */
  int max_degree_difference = 1;
  /** \brief ... and the angle between a new edge and every already matched edge at a
    * shared node agrees with its counterpart up to this, in degrees (paper: ±10°). */
  double max_angle_difference_deg = 10.0;
  /** \brief Skip over degree-2 nodes (over-segmented edges), on the target side and on
    * the source side (paper: "we allow for over-segmentation of edges"). */
  bool over_segmentation = true;
  /** \brief At most this many degree-2 nodes skipped per matched edge. */
  int max_skipped_nodes = 3;
  /** \brief A degree-2 node is skipped only if the line continues through it almost
    * straight: π − (angle between its two edges) ≤ this (not in the paper; default 45°).
    * Keeps a chain from turning round a corner. */
  float max_skip_turn_angle = 0.78539816339744831f;
  /** \brief One-step lookahead: when a tested pair would map a source node onto a new
    * target node, every edge end at either node without an angle counterpart (within
    * max_angle_difference_deg) at the other adds this to the pair's deviation (not in the
    * paper; default 0.5, comparable to |ln l/l'| ≤ ln 3). It tells a corner from a
    * skipped straight node when the lengths alone cannot. 0 disables it. */
  float lookahead_penalty = 0.5f;
  /** \brief A pairwise match is kept only with at least this many graph elements
    * (matched source edges + covered source nodes) (paper: 5). A solution's source
    * subgraph needs as many. */
  int min_elements = 5;
  /** \brief Random seed edges per outer iteration (paper: 200 rounds). */
  int rounds = 200;
  /** \brief Outer iterations, each with fresh random seed edges; the best solution over
    * all is kept (paper: 100). */
  int outer_iterations = 100;
  /** \brief A match is kept in a solution only if it covers at least this fraction of
    * the largest match's source edges (paper: 60 %), counted in segment units (see
    * GraphMatching). */
  double min_overlap = 0.6;
  /** \brief A solution (group) is accepted only with at least this many complete
    * instances, the source counted (2 = at least one complete copy). Default 3: a shape
    * space from two examples is the line through them, so any two similar pieces would
    * qualify (the two end caps of a cornice), and they are rarely a repeated part. */
  int min_complete_instances = 3;
  /** \brief At most this many groups; after each accepted group its edges are removed
    * and the search repeated. 0 = no cap. */
  int max_groups = 16;
  /** \brief Skip a seed edge that lies in the reference or a complete instance of the
    * best solution found so far in the same search: it would rebuild that group from
    * another reference. Seeds skipped for a best solution that is superseded later are
    * evaluated after all. An acceleration, not in the paper; false = evaluate every
    * drawn seed edge (up to the budget). */
  bool skip_explained_seeds = true;
  /** \brief Work budget of one search (one group), in elementary match tests (one
    * candidate edge or chain tested against a source edge, or one pairwise growth
    * started); 0 = unlimited. Seed edges are evaluated in draw order until the budget is
    * spent, so the result does not depend on the thread count. One unit costs about
    * 0.1 µs; a 2000-edge graph needs ~3e6 for its first search. */
  double max_work = 4.0e6;
  /** \brief Work budget of all searches together (no further group is searched once it
    * is spent; each search gets at most what is left); 0 = unlimited. */
  double max_total_work = 8.0e6;
  /** \brief Tie-break between otherwise equal matches (e.g. a mirror-symmetric pattern
    * matched straight and mirrored): a match's cost is the RMS residual of the best
    * rigid fit of its node positions (relative to the target's spread) plus this × the
    * fitted rotation angle / π; the cheaper one wins. */
  float rotation_preference = 0.05f;
  /** \brief Seed of the random seed-edge draws (same seed, same result). */
  std::uint64_t seed = 1;
  /** \brief Worker threads; 0 = all cores. The result does not depend on it. */
  int threads = 0;

  /** \brief The values a configuration file sets (the "matching" group of Parameters,
    * which takes seed and threads from its "general" group): v (JSON name, value, min,
    * max, one-line meaning) for each, see Parameters::forEach. Only the ratios, counts
    * and angles are there; none depends on the units. */
  template <typename Self, typename Visitor>
  static void
  visit (Self& s, Visitor&& v)
  {
    constexpr double inf = std::numeric_limits<double>::infinity ();
    v ("max_length_ratio", s.max_length_ratio, 1, 1000, "edges match only within this length ratio (paper: 3)");
    v ("max_curvature_factor", s.max_curvature_factor, 1, 1000,
       "... and mean crease curvatures of one sign within this factor (paper: 3)");
    v ("max_degree_difference", s.max_degree_difference, 0, 100,
       "... and end-node degrees within this difference (paper: 1)");
    v ("max_angle_difference_deg", s.max_angle_difference_deg, 0, 180,
       "... and angles to matched neighbouring edges within this, degrees (paper: 10)");
    v ("over_segmentation", s.over_segmentation, 0, 1, "skip degree-2 nodes of over-segmented edges (paper: yes)");
    v ("min_elements", s.min_elements, 1, 100000, "graph elements a match needs at least (paper: 5)");
    v ("rounds", s.rounds, 1, 1000000, "random seed edges per outer iteration (paper: 200)");
    v ("outer_iterations", s.outer_iterations, 1, 1000000, "outer iterations of the matching (paper: 100)");
    v ("min_overlap", s.min_overlap, 0, 1,
       "matches must cover this fraction of the largest match's edges (paper: 0.6)");
    v ("min_complete_instances", s.min_complete_instances, 2, 1000000,
       "complete instances, the reference counted, a group needs");
    v ("max_groups", s.max_groups, 0, 1000000, "at most this many groups, 0 = no cap");
    v ("max_work", s.max_work, 0, inf,
       "work budget of one group's search in elementary match tests (~0.1 us each), 0 = unlimited");
    v ("max_total_work", s.max_total_work, 0, inf, "work budget of all searches together, 0 = unlimited");
  }
};

} // namespace pcl_subsym
