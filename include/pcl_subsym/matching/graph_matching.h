/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Stage 5 of the pipeline (Berner et al. 2011, §4.1):
 *
 *   GraphMatching            the graph correspondence estimator: randomized greedy
 *                            subgraph matching of a FeatureGraph with itself, from random
 *                            seed edges, grouped into "multiple instances" solutions
 *                            scored by (complete instances) × (edges);
 *   GraphMatchingResult      its output: groups of instances of one source subgraph, each
 *                            instance an edge map (with over-segmented chains) and a node
 *                            map;
 *   edgePairs / nodeCorrespondences   flat views of an instance.
 *
 * The corresponding points of a group's instances (the input of its subspace model) are
 * computed from this result by subspace/discrete_samples.h.
 *
 * Only the FeatureGraph struct is used (not how it was extracted).
 */
#pragma once

#include <pcl_subsym/features/feature_graph.h>
#include <pcl_subsym/matching/graph_matching_parameters.h>

#include <pcl/correspondence.h>

#include <Eigen/Core>

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace pcl_subsym
{

/** \brief An edge walked in a given direction: reversed = from its target node to its
  * source node. */
struct OrientedEdge
{
  int edge = -1;
  bool reversed = false;
};

/** \brief One matched element: a chain of source edges mapped onto a chain of target
  * edges, walked in corresponding directions (chain start ↔ chain start). Without
  * over-segmentation both chains have one edge. Chains run through skipped degree-2
  * nodes; at most one of the two has more than one edge. Normalised so that a
  * one-edge source chain is walked forwards (and a longer one starts at its
  * lower-numbered end edge). Points correspond by normalised arc length along the whole
  * chains. */
struct GraphEdgeCorrespondence
{
  std::vector<OrientedEdge> source;
  std::vector<OrientedEdge> target;
};

/** \brief One instance of a group's source subgraph: the map from source edges and nodes
  * to target edges and nodes. */
struct GraphInstance
{
  /** \brief The edge map, sorted by the first source edge. Only source edges of the
    * group's source subgraph appear. */
  std::vector<GraphEdgeCorrespondence> elements;
  /** \brief The node map (source node, target node) at chain ends, sorted by source node;
    * injective. Skipped degree-2 nodes are not in it. */
  std::vector<std::pair<int, int>> nodes;
  /** \brief The target edges (sorted). Disjoint from the group's source edges and from
    * every other instance of the group. */
  std::vector<int> edges;
  /** \brief Number of source-subgraph edges covered. */
  int covered_edges = 0;
  /** \brief Covered fraction of the source subgraph in segment units (1 = complete). */
  double coverage = 0.0;
  /** \brief True when every edge of the group's source subgraph is covered. */
  bool complete = false;
  /** \brief Sum over elements of |ln l/l'| + |ln k/k'| + the angle differences (rad). */
  double deviation = 0.0;
  /** \brief The tie-break cost (see GraphMatchingParameters::rotation_preference). */
  double cost = 0.0;
  /** \brief The candidate the growth started from: the seed's image and orientation. */
  int seed_target_edge = -1;
  bool seed_reversed = false;
};

/** \brief A group of instances of one source subgraph (the "multiple instances" solution
  * of one seed round).
  * \note Berner et al. 2011, §4.1 ("Multiple instances"). */
struct GraphMatchGroup
{
  /** \brief Edges and nodes of the source subgraph (the reference instance), sorted. */
  std::vector<int> source_edges;
  std::vector<int> source_nodes;
  /** \brief The reference instance: the source subgraph mapped onto itself (identity). */
  GraphInstance reference;
  /** \brief The other instances: complete ones first, then partial ones (each covering
    * at least min_overlap of the source edges), by decreasing coverage and cost. */
  std::vector<GraphInstance> instances;
  /** \brief (complete instances, the reference counted) × (source edges, in segment
    * units: equal to the number of source edges unless the source is over-segmented). */
  double score = 0.0;
  /** \brief Complete instances, the reference counted. */
  int num_complete = 0;
  /** \brief The seed edge of the winning round, and where it was drawn. */
  int seed_edge = -1;
  int outer_iteration = -1;
  int round = -1;
  /** \brief Distinct seed edges evaluated and work spent by this group's search (in
    * the sequential replay; speculative evaluations are not counted). */
  int seeds_evaluated = 0;
  double work = 0.0;
};

/** \brief Counters of one GraphMatching::compute. */
struct GraphMatchingStatistics
{
  /** \brief Searches run (accepted groups + the final unsuccessful one). */
  int searches = 0;
  /** \brief Rounds drawn, distinct seed edges evaluated, pairwise growths run. */
  long long rounds = 0;
  long long seeds_evaluated = 0;
  long long growths = 0;
  /** \brief Elementary match tests (the unit of max_work). */
  double work = 0.0;
  /** \brief True when some search stopped at the work budget. */
  bool budget_exhausted = false;
  /** \brief Statically compatible (seed, candidate, orientation) pairs of the
    * evaluated seeds, summed over the searches. */
  long long candidate_pairs = 0;
  /** \brief Best groups turned down as slices of an extrusion (see GraphMatching). */
  int rejected_slices = 0;
};

/** \brief The output of GraphMatching::compute. */
struct GraphMatchingResult
{
  std::vector<GraphMatchGroup> groups;
  GraphMatchingStatistics statistics;

  void
  clear ()
  {
    groups.clear ();
    statistics = GraphMatchingStatistics ();
  }
};

/** \brief GraphMatching is the correspondence estimator of stage 5: it finds repeated
  * subgraphs of a feature graph by randomized greedy graph matching.
  *
  * **Edge compatibility** (static, both orientations): same kind, length ratio ≤
  * max_length_ratio, same-signed curvatures within max_curvature_factor, degrees of the
  * corresponding end nodes within ±max_degree_difference. A chain of edges through
  * degree-2 nodes has the summed length, the length-weighted mean curvature, the kind of
  * the larger length share and the degrees of its end nodes.
  *
  * **Growth** of one pairwise match from a seed pair (e → e', orientation): the node map
  * starts with e's end nodes; matched source nodes are visited breadth first (in mapping
  * order), and every unmatched source edge at a visited node v (in node.edges order) is
  * tested against every unused target edge at the image v' of v. A test accepts when the
  * pair is compatible, the angle between the new edge and every already matched edge at
  * v agrees with the target's within max_angle_difference_deg, and the loop topology agrees:
  * if the source edge's far node is mapped, the target's far node must be its image (and
  * the angles there agree too), otherwise the target's far node must be unmapped (the
  * node map stays injective). Among the accepted targets the one with the smallest
  * deviation |ln l/l'| + |ln k/k'| + Σ|Δangle| wins (ties: first in node order).
  * **Over-segmentation**: besides single edges, chains that continue through degree-2
  * nodes (unmapped, almost straight, at most max_skipped_nodes) are tested: one source
  * edge against target chains of 1…m edges and source chains of 2…m edges against one
  * target edge; the smallest deviation decides, so a chain is only taken when it fits
  * the expected length and curvature better than its prefixes. The growth never maps an
  * edge onto itself and keeps source and target edges disjoint (no self-overlap).
  * Matches with fewer than min_elements elements are dropped. A one-step lookahead
  * (lookahead_penalty) adds to the deviation of a pair whose new far nodes disagree in
  * their angle configuration.
  * **Segment units**: sizes, overlaps and scores count an edge that is one of k pieces of
  * a straight line through degree-2 nodes (the nodes over-segmentation may skip) as 1/k,
  * so an over-segmented copy neither scores higher as a source nor lets a partial match
  * pass the overlap test by its extra pieces. Completeness is exact (every source edge).
  * Candidates of the seed that cannot grow past the seed edge (no pair of neighbouring
  * edges agreeing in angle, and in attributes unless a chain could start there) are
  * pruned statically when min_elements > 3 (a lone edge has 3 elements).
  *
  * **Round** (one random seed edge e): all candidates of e are grown; the largest match
  * (most source edges in segment units; ties: more edges, more elements, lower cost,
  * lower deviation) defines the source subgraph S; every match is restricted to the
  * elements whose source edges lie in S and kept if it covers ≥ min_overlap of S and
  * none of its target edges lies in S; matches sharing target edges are resolved
  * greedily (complete first, then coverage, cost, deviation). The round's solution
  * scores (1 + complete matches) × |S| (segment units). A round's outcome depends only on
  * its seed edge, so it is computed once per seed edge and search.
  * **Search**: outer_iterations × rounds seed edges are drawn uniformly from the
  * available edges (outer iteration o uses its own std::mt19937_64 seeded from
  * (seed, group, o), round r takes its r-th draw); the best solution over all rounds
  * wins (higher score, then more instances, then the earlier round): the best of the
  * 200 rounds of every outer iteration, and the best of the 100 outer iterations.
  * Distinct seed edges are evaluated in draw order until max_work is spent; with
  * skip_explained_seeds, a seed inside the reference or a complete instance of the best
  * solution so far is skipped (reconsidered if that best is superseded), so every seed
  * not explained by the final best is evaluated. The evaluation runs in parallel
  * (speculatively), followed by a sequential replay that applies these rules exactly.
  * **Groups**: an accepted solution (≥ min_complete_instances complete, ≥ min_elements)
  * becomes a group; its edges (all instances, partial ones too) are removed and the search
  * repeats, until no solution is found, max_groups is reached or max_total_work is spent.
  * Later groups may score higher than earlier ones: removing edges can shrink a seed's
  * largest match.
  *
  * Results are independent of the thread count. Holds a shared reference to the input
  * graph; not thread-safe while computing; const getters are thread-safe.
  * \note Berner et al. 2011, §4.1.
  *
  * \code
  * pcl_subsym::GraphMatching matching; // the paper's rules by default
  * matching.setInputGraph (std::make_shared<const pcl_subsym::FeatureGraph> (graph));
  * pcl_subsym::GraphMatchingResult matches;
  * if (matching.compute (matches))
  *   for (const auto& group : matches.groups) // source_edges: the reference; instances: its copies
  *     std::cout << group.instances.size () + 1 << " instances\n";
  * \endcode
  */
class GraphMatching
{
public:
  using Ptr = std::shared_ptr<GraphMatching>;
  using ConstPtr = std::shared_ptr<const GraphMatching>;

  GraphMatching ();

  /** \brief The feature graph (attributes filled, see FeatureGraph::updateAttributes). */
  void
  setInputGraph (const FeatureGraph::ConstPtr& graph)
  {
    graph_ = graph;
  }
  FeatureGraph::ConstPtr
  getInputGraph () const
  {
    return graph_;
  }

  /** \brief Restrict the matching to these edges (like setIndices); empty = all. */
  void
  setEdgeIndices (const std::vector<int>& edges)
  {
    edge_indices_ = edges;
  }
  const std::vector<int>&
  getEdgeIndices () const
  {
    return edge_indices_;
  }

  /** \brief All parameters at once. */
  void
  setParameters (const GraphMatchingParameters& p)
  {
    params_ = p;
  }
  const GraphMatchingParameters&
  getParameters () const
  {
    return params_;
  }

  /** \brief Length ratio bound (paper: 3). */
  void
  setMaxLengthRatio (double v)
  {
    params_.max_length_ratio = v;
  }
  double
  getMaxLengthRatio () const
  {
    return params_.max_length_ratio;
  }
  /** \brief Curvature factor bound (paper: 3). */
  void
  setMaxCurvatureFactor (double v)
  {
    params_.max_curvature_factor = v;
  }
  double
  getMaxCurvatureFactor () const
  {
    return params_.max_curvature_factor;
  }
  /** \brief Curvature magnitude counted as zero. */
  void
  setZeroCurvature (float v)
  {
    params_.zero_curvature = v;
  }
  float
  getZeroCurvature () const
  {
    return params_.zero_curvature;
  }
  /** \brief End-node degree tolerance (paper: ±1). */
  void
  setMaxDegreeDifference (int v)
  {
    params_.max_degree_difference = v;
  }
  int
  getMaxDegreeDifference () const
  {
    return params_.max_degree_difference;
  }
  /** \brief Angle tolerance in degrees (paper: 10). */
  void
  setMaxAngleDifferenceDeg (double v)
  {
    params_.max_angle_difference_deg = v;
  }
  double
  getMaxAngleDifferenceDeg () const
  {
    return params_.max_angle_difference_deg;
  }
  /** \brief Skip over-segmentation nodes (default true). */
  void
  setOverSegmentation (bool v)
  {
    params_.over_segmentation = v;
  }
  bool
  getOverSegmentation () const
  {
    return params_.over_segmentation;
  }
  /** \brief Degree-2 nodes skipped per element at most. */
  void
  setMaxSkippedNodes (int v)
  {
    params_.max_skipped_nodes = v;
  }
  int
  getMaxSkippedNodes () const
  {
    return params_.max_skipped_nodes;
  }
  /** \brief Straightness bound at skipped nodes, radians. */
  void
  setMaxSkipTurnAngle (float v)
  {
    params_.max_skip_turn_angle = v;
  }
  float
  getMaxSkipTurnAngle () const
  {
    return params_.max_skip_turn_angle;
  }
  /** \brief Minimum graph elements of a match (paper: 5). */
  void
  setMinElements (int v)
  {
    params_.min_elements = v;
  }
  int
  getMinElements () const
  {
    return params_.min_elements;
  }
  /** \brief Rounds per outer iteration (paper: 200). */
  void
  setRounds (int v)
  {
    params_.rounds = v;
  }
  int
  getRounds () const
  {
    return params_.rounds;
  }
  /** \brief Outer iterations (paper: 100). */
  void
  setOuterIterations (int v)
  {
    params_.outer_iterations = v;
  }
  int
  getOuterIterations () const
  {
    return params_.outer_iterations;
  }
  /** \brief Overlap with the largest match (paper: 60 %). */
  void
  setMinOverlap (double v)
  {
    params_.min_overlap = v;
  }
  double
  getMinOverlap () const
  {
    return params_.min_overlap;
  }
  /** \brief Complete instances (source counted) needed for a group. */
  void
  setMinCompleteInstances (int v)
  {
    params_.min_complete_instances = v;
  }
  int
  getMinCompleteInstances () const
  {
    return params_.min_complete_instances;
  }
  /** \brief Cap on the number of groups (0 = none). */
  void
  setMaxGroups (int v)
  {
    params_.max_groups = v;
  }
  int
  getMaxGroups () const
  {
    return params_.max_groups;
  }
  /** \brief Skip seeds explained by the best solution so far (default true). */
  void
  setSkipExplainedSeeds (bool v)
  {
    params_.skip_explained_seeds = v;
  }
  bool
  getSkipExplainedSeeds () const
  {
    return params_.skip_explained_seeds;
  }
  /** \brief Work budget per search (0 = unlimited). */
  void
  setMaxWork (double v)
  {
    params_.max_work = v;
  }
  double
  getMaxWork () const
  {
    return params_.max_work;
  }
  /** \brief Lookahead penalty per unmatched far-node edge end. */
  void
  setLookaheadPenalty (float v)
  {
    params_.lookahead_penalty = v;
  }
  float
  getLookaheadPenalty () const
  {
    return params_.lookahead_penalty;
  }
  /** \brief Work budget of all searches (0 = unlimited). */
  void
  setMaxTotalWork (double v)
  {
    params_.max_total_work = v;
  }
  double
  getMaxTotalWork () const
  {
    return params_.max_total_work;
  }
  /** \brief Tie-break weight of the rotation angle. */
  void
  setRotationPreference (float v)
  {
    params_.rotation_preference = v;
  }
  float
  getRotationPreference () const
  {
    return params_.rotation_preference;
  }
  /** \brief Random seed. */
  void
  setSeed (std::uint64_t v)
  {
    params_.seed = v;
  }
  std::uint64_t
  getSeed () const
  {
    return params_.seed;
  }
  /** \brief Worker threads (0 = all cores). */
  void
  setNumberOfThreads (unsigned int nr_threads = 0)
  {
    params_.threads = static_cast<int> (nr_threads);
  }
  unsigned int
  getNumberOfThreads () const
  {
    return static_cast<unsigned int> (params_.threads);
  }

  /** \brief Find the groups of repeated subgraphs.
    * \param[out] result the groups (cleared first; empty when nothing is found, which
    * is a success)
    * \return false (with PCL_ERROR, result cleared) when no graph is set, the graph is
    * inconsistent (ids out of range, attributes not computed) or a parameter is out of
    * range. */
  bool
  compute (GraphMatchingResult& result);

  /** \brief Grow one pairwise match from a given seed pair, with the rules of compute
    * (useful for user-given seeds and for inspection). The match is not restricted to a
    * source subgraph: the instance's elements are all grown elements, covered_edges
    * their source edges, complete = true, and min_elements is not applied.
    * \param[in] seed_edge the source edge
    * \param[in] target_edge the target edge
    * \param[in] reversed false: seed source node ↦ target source node; true: ↦ target
    * target node
    * \param[out] match the grown match (cleared on failure)
    * \param[out] source_edges when given, the matched source edges (sorted)
    * \return false when the inputs are invalid or the pair is not compatible. */
  bool
  growMatch (int seed_edge, int target_edge, bool reversed, GraphInstance& match,
             std::vector<int>* source_edges = nullptr);

  const std::string&
  getClassName () const
  {
    return name_;
  }

private:
  bool
  initCompute ();

  FeatureGraph::ConstPtr graph_;
  std::vector<int> edge_indices_;
  GraphMatchingParameters params_;
  std::string name_;
};

/** \brief One (source edge, target edge) pair of an instance, with their relative
  * direction; for chains, every source/target pair whose parameter ranges overlap. */
struct GraphEdgePair
{
  int source = -1;
  int target = -1;
  /** \brief True when the two edges correspond in opposite directions. */
  bool reversed = false;
};

/** \brief The instance's edge map flattened to (source edge → target edge, reversed). */
std::vector<GraphEdgePair>
edgePairs (const FeatureGraph& graph, const GraphInstance& instance);

/** \brief The node map as correspondences between the nodes' crease points
  * (index_query = source node's point_index, index_match = target node's, distance the
  * Euclidean distance); nodes without a point index are left out. */
void
nodeCorrespondences (const FeatureGraph& graph, const GraphInstance& instance, pcl::Correspondences& correspondences);

} // namespace pcl_subsym
