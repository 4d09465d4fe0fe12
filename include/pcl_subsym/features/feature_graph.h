/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Stage 4 of the pipeline: the feature graph of crease lines (Berner et al. 2011, §4.1).
 *
 *   CreaseSkeleton         the thinned crease points as a point graph (the output of
 *                          CreaseSegmentation, or of buildCreaseSkeleton for lines that
 *                          come from elsewhere);
 *   FeatureGraph           nodes at line ends and crossings, edges = crease polylines with
 *                          the matching attributes of §4.1 (plain vectors, built once and
 *                          walked many times by the randomized graph matching);
 *   FeatureGraphExtraction builds a FeatureGraph from a CreaseSkeleton.
 *
 * The graph's files (`graph.json`, `graph.ply`, `creases.pcd`) are written and read by
 * pcl_subsym/io/graph_io.h.
 *
 * This header stays light (Eigen and the standard library only; PCL types are forward
 * declared) so that the matching stage can include it cheaply.
 */
#pragma once

#include <Eigen/Core>

#include <array>
#include <memory>
#include <string>
#include <vector>

namespace pcl
{
template <typename PointT>
class PointCloud;
struct PointIndices;
} // namespace pcl

namespace pcl_subsym
{

struct SignedCurvature;
struct CreasePoint;

/** \brief Thinned crease points as a point graph: the input of FeatureGraphExtraction.
  *
  * All arrays are indexed by the crease point's local id in [0, size()). neighbours is
  * symmetric and holds local ids. A plain value type; copies are deep; const access is
  * thread-safe.
  * \note Berner et al. 2011, §4.1 ("shrink the remaining area to thin lines and crossings").
  */
struct CreaseSkeleton
{
  using Ptr = std::shared_ptr<CreaseSkeleton>;
  using ConstPtr = std::shared_ptr<const CreaseSkeleton>;

  /** \brief Index of each crease point in the input cloud. */
  std::vector<int> indices;
  /** \brief Position of each crease point (the input point's). */
  std::vector<Eigen::Vector3f> positions;
  /** \brief Optional (empty or one per point): the centre of the crease region around each
    * point, the mean of the thresholded region's points within the graph radius. A thinned
    * line on a sampled crease hops between the two sampled sides; its centres lie on the
    * crease. FeatureGraphExtraction uses them instead of positions when present. */
  std::vector<Eigen::Vector3f> centres;
  /** \brief +1 on ridges (k_max > 0), -1 on valleys (k_max < 0). */
  std::vector<int> kinds;
  /** \brief Signed k_max of each crease point. */
  std::vector<float> kmax;
  /** \brief The crease line (connected thinned component) each point belongs to. */
  std::vector<int> components;
  /** \brief Adjacent crease points (local ids) on the same line. */
  std::vector<std::vector<int>> neighbours;
  /** \brief The neighbourhood radius of the graph the lines were thinned on (absolute
    * units, ~2x the mean point spacing); the extraction's length defaults derive from it. */
  float radius = 0.0f;

  std::size_t
  size () const
  {
    return indices.size ();
  }
  bool
  empty () const
  {
    return indices.empty ();
  }
  void
  clear ();
};

/** \brief The feature graph of §4.1: nodes at crease line ends and crossings, edges the
  * crease polylines between them, tagged with the attributes the graph matching compares.
  *
  * A plain struct of vectors (ids are positions in the vectors). Node degrees count edge
  * ends, so a closed loop is a self-loop edge (source == target) at a node of degree 2 and
  * appears twice in that node's edge list. Angles are in radians.
  * A value type; copies are deep; const access is thread-safe.
  * \note Berner et al. 2011, §4.1 ("each edge in the graph is tagged by ... the intrinsic
  * length, ... the average principal curvature ..., the outdegree of its two adjacent
  * vertices, and the angles between the edge and further edges adjacent to the vertices").
  */
struct FeatureGraph
{
  using Ptr = std::shared_ptr<FeatureGraph>;
  using ConstPtr = std::shared_ptr<const FeatureGraph>;

  struct Node
  {
    /** \brief Node position (a line end, or the estimated crossing point). */
    Eigen::Vector3f position = Eigen::Vector3f::Zero ();
    /** \brief Number of incident edge ends (a self-loop counts twice). */
    int degree = 0;
    /** \brief Incident edge ids, one entry per incident edge end (size() == degree). */
    std::vector<int> edges;
    /** \brief Index in the input cloud of the crease point that represents the node
      * (-1 when unknown, e.g. after graphFromJson). */
    int point_index = -1;
  };

  /** \brief Another edge end at the same node, seen from one edge end. */
  struct Adjacency
  {
    /** \brief Id of the other edge (may be the edge itself for a self-loop). */
    int edge = -1;
    /** \brief Which end of that edge is at the node: 0 source, 1 target. */
    int end = 0;
    /** \brief Angle in [0, pi] between the two edges' initial tangents at the node. */
    float angle = 0.0f;
  };

  /** \brief One end of an edge: ends[0] is at the source node, ends[1] at the target. */
  struct End
  {
    /** \brief The node this end is at. */
    int node = -1;
    /** \brief Degree of that node (copied for fast matching). */
    int degree = 0;
    /** \brief Unit initial tangent of the edge leaving the node: the principal direction
      * of the polyline points within the tangent length of the node
      * (FeatureGraphExtraction::setTangentLength, at most half the edge), oriented away
      * from the node. */
    Eigen::Vector3f tangent = Eigen::Vector3f::Zero ();
    /** \brief The other edge ends at the node with their angles, in node.edges order. */
    std::vector<Adjacency> adjacent;
  };

  struct Edge
  {
    /** \brief Source and target node ids (== ends[0].node, ends[1].node). */
    int source = -1;
    int target = -1;
    /** \brief +1 ridge, -1 valley. */
    int kind = 0;
    /** \brief Intrinsic length: the length of the polyline. */
    float length = 0.0f;
    /** \brief Mean signed k_max of the crease points along the edge. */
    float curvature = 0.0f;
    /** \brief Polyline from the source node to the target node: input-cloud indices of its
      * points, the first and last being the nodes' point_index. */
    std::vector<int> indices;
    /** \brief Polyline positions, same size as indices; the first and last are the node
      * positions, the others the crease points' positions after the light smoothing of
      * FeatureGraphExtraction::setSmoothingIterations. */
    std::vector<Eigen::Vector3f> polyline;
    /** \brief The two ends (degrees, tangents, angles to the neighbouring edges). */
    std::array<End, 2> ends;
  };

  std::vector<Node> nodes;
  std::vector<Edge> edges;

  bool
  empty () const
  {
    return nodes.empty () && edges.empty ();
  }
  void
  clear ()
  {
    nodes.clear ();
    edges.clear ();
  }

  /** \brief The node at the other end of an edge (for a self-loop the node itself). */
  int
  otherNode (int edge, int node) const
  {
    const Edge& e = edges[edge];
    return e.source == node ? e.target : e.source;
  }

  /** \brief Recompute everything derivable from nodes' positions, the edges' source,
    * target and polylines: node degrees and edge lists, edge lengths, end degrees,
    * tangents (over arc length tangent_length from each node, at most half the edge) and
    * angles. Called by FeatureGraphExtraction and graphFromJson.
    * \param[in] tangent_length arc length over which the initial tangents are fitted. */
  void
  updateAttributes (float tangent_length);
};

/** \brief Builds a FeatureGraph from thinned crease points.
  *
  * Algorithm (deterministic, O(n log n) in the number of crease points):
  *  1. Gap closing: a line end (a crease point with at most one neighbour) is linked to
  *     the nearest crease point of another line within the join distance that is closer
  *     than the skeleton radius or lies ahead of it (within 60° of the line's direction
  *     over its last half radius), so ridges and valleys (or lines broken by the
  *     threshold) meet at a node.
  *  2. Nodes: line ends (degree <= 1), connected clusters of crossing points
  *     (degree >= 3) and points next to a line of another kind (ridge, valley, border)
  *     become nodes; the chains of degree-2 points between them become
  *     edges; a closed loop without a node gets one node at its lowest-index point.
  *  3. Pruning, repeated until nothing changes: degree-2 nodes between two edges of the
  *     same kind are dissolved (the edges joined); spur edges (one free end, the other
  *     at a crossing) shorter than the minimum edge length are removed with their free
  *     node, shortest first; isolated edges shorter than it, and self-loops shorter than
  *     the bridge length (setBridgeLength), are removed;
  *     then edges shorter than the bridge length (setBridgeLength, at least the minimum
  *     edge length) between two nodes that are not free ends (crossings, corners, or the
  *     degree-2 nodes where a ridge meets a valley) are contracted, shortest first, and
  *     their nodes merged, unless the merged node's points would spread farther than the
  *     bridge length from their centroid (a tangle of short creases is not collapsed
  *     into one hub).
  *  3b. Corners (setCornerAngle): a line turning by more than the corner angle between
  *     the chords over the corner reach before and after a point gets a node there (the
  *     sharpest first, none within the reach of another or of a line end; a loop alone
  *     at its node is walked cyclically and its node moved to its first corner).
  *  3c. Unresolved steps (setStepMergeDistance): a node whose edges are all ridges and
  *     one whose edges are all valleys, closer than the merge distance and not joined by
  *     an edge, are merged, closest pairs first. Then step 3 runs again.
  *     3b and 3c make the graph independent of whether a crease shorter than the
  *     curvature resolution survived thinning: where it survives it is contracted
  *     (step 3); where it is lost, the corners of the lines it joined are nodes (3b)
  *     and are merged (3c), which gives the same graph.
  *  4. Node positions: the centroid of the node's crease points (their centres when the
  *     skeleton has them); a crossing (degree >= 3) is moved to the least-squares
  *     intersection of its edges' arm lines (fitted over the tangent length) when that is
  *     well conditioned and within reach of the node's points.
  *  5. Polylines: node position, the edge's crease points (those behind a moved crossing
  *     trimmed), node position; interior positions Taubin-smoothed
  *     (setSmoothingIterations). Indices keep the crease points' input indices.
  *  6. Attributes: mean signed k_max of the edge's crease points, then
  *     FeatureGraph::updateAttributes (length, degrees, tangents, angles).
  *
  * Holds a shared reference to the input skeleton; not thread-safe while computing.
  * \note Berner et al. 2011, §4.1 ("We place feature points at each line end and at each
  * intersection ... the intermediate line segments acting as edges").
  *
  * \code
  * pcl_subsym::FeatureGraphExtraction extraction;
  * extraction.setInputSkeleton (creases.getSkeleton ());
  * extraction.setMinEdgeLength (2.0f * neighbour_radius);
  * extraction.setResolution (curvature_radius);
  * pcl_subsym::FeatureGraph graph;
  * extraction.compute (graph); // nodes at crossings, ends and corners; edges with attributes
  * \endcode
  */
class FeatureGraphExtraction
{
public:
  using Ptr = std::shared_ptr<FeatureGraphExtraction>;
  using ConstPtr = std::shared_ptr<const FeatureGraphExtraction>;

  FeatureGraphExtraction ();

  /** \brief The thinned crease points (CreaseSegmentation::getSkeleton). */
  void
  setInputSkeleton (const CreaseSkeleton::ConstPtr& skeleton)
  {
    skeleton_ = skeleton;
  }
  CreaseSkeleton::ConstPtr
  getInputSkeleton () const
  {
    return skeleton_;
  }

  /** \brief Edges shorter than this are pruned (spurs, short loops) or contracted (between
    * crossings). 0 (default) = 2 x the skeleton radius (about 4 point spacings);
    * features shorter than this are not resolved. */
  void
  setMinEdgeLength (float length)
  {
    min_edge_length_ = length;
  }
  float
  getMinEdgeLength () const
  {
    return min_edge_length_;
  }

  /** \brief Arc length over which an edge's initial tangent at a node is fitted (and over
    * which the arms of a crossing are fitted to place it), at most half the edge.
    * 0 (default) = max(4 x the skeleton radius, 5 R) with R the resolution (about 11
    * and 20 point spacings with the pipeline's defaults: the crease points near a
    * crossing wander by up to a spacing, a thinned line is rounded over about R at a
    * corner, and a node merged from an unresolved step lies up to 1.5 R off its lines;
    * measured on the facade's merged corners, reaches of 2.7 R / 4.6 R give angle
    * spreads of 25° / 10°, against the matching's ±10°). */
  void
  setTangentLength (float length)
  {
    tangent_length_ = length;
  }
  float
  getTangentLength () const
  {
    return tangent_length_;
  }

  /** \brief Line ends are linked to another line within this distance (step 1).
    * 0 (default) = 2.5 x the skeleton radius (the curvature of two creases interferes
    * within the curvature radius of their meeting point, so a line often stops a few
    * spacings short of the line it runs into); negative disables gap closing. */
  void
  setJoinDistance (float distance)
  {
    join_distance_ = distance;
  }
  float
  getJoinDistance () const
  {
    return join_distance_;
  }

  /** \brief Place crossings at the least-squares intersection of their edges' tangent
    * lines (default true), or at the centroid of the crossing's crease points. */
  void
  setRefineNodePositions (bool refine)
  {
    refine_nodes_ = refine;
  }
  bool
  getRefineNodePositions () const
  {
    return refine_nodes_;
  }

  /** \brief Iterations of Taubin (lambda = 0.5, mu = -0.53) smoothing of every edge's
    * interior polyline positions, ends fixed, before lengths and tangents are measured
    * (default 3). It removes the zigzag of a thinned line that hops between the two
    * sampled sides of a crease (which lengthens it by up to 10 %) without shrinking it;
    * 0 keeps the crease points' positions. */
  void
  setSmoothingIterations (int iterations)
  {
    smoothing_iterations_ = iterations;
  }
  int
  getSmoothingIterations () const
  {
    return smoothing_iterations_;
  }

  /** \brief The curvature resolution R: the radius of the fit the crease curvature came
    * from (SignedCurvatureEstimation's search radius). Creases closer than about 2 R
    * interfere in the fit, so structure below that scale is not resolved reliably: the
    * bridge length, merge distance and corner reach derive from it. 0 (default) =
    * 1.5 x the skeleton radius (the pipeline's default fit radius of 4 spacings over its
    * crease-graph radius of 2.7 spacings). */
  void
  setResolution (float radius)
  {
    resolution_ = radius;
  }
  float
  getResolution () const
  {
    return resolution_;
  }

  /** \brief Edges between two nodes that are not free ends (crossings, corners, ridge /
    * valley meetings) shorter than max(this, the minimum edge length) are contracted
    * (step 3). 0 (default) = 2 R: a crease that short (a reveal's corner between its front
    * ridge and back valley) lies within the fit of its neighbours everywhere, so whether
    * it survives thinning, and how long it measures, depends on the sampling; contracting
    * it always gives every copy the same graph. Measured on the thinned lines, between
    * the crossing clusters' centroids, such a crease is up to ~R shorter than it is, so
    * the default is 3 R, not 2 R (at 2 R the facade's 0.3-deep reveal corners measure
    * 1.85 R at 300k points and half of them survive). Negative = the minimum edge
    * length only. The length in force (getUsedBridgeLength) is this moved into the widest
    * gap of the candidate bridges' lengths within a factor √2 of it: a repeated
    * structure's bridges have nearly one length, and a threshold among them would
    * contract some copies' bridges and not others'. */
  void
  setBridgeLength (float length)
  {
    bridge_length_ = length;
  }
  float
  getBridgeLength () const
  {
    return bridge_length_;
  }

  /** \brief A ridge-only node and a valley-only node closer than this that no edge joins
    * are merged (step 3c): the two sides of a step whose crease between them is below the
    * resolution (lost in thinning), so the graph is the same as when that crease survives
    * and is contracted. 0 (default) = 3 R (the bridge length's default); negative
    * disables. Nodes of one kind are never merged: the valleys around two neighbouring
    * keys stay apart however close. The distance in force (getUsedStepMergeDistance) is
    * this moved into the widest gap of the candidate pairs' distances within a factor √2
    * of it, as the bridge length is. */
  void
  setStepMergeDistance (float distance)
  {
    merge_distance_ = distance;
  }
  float
  getStepMergeDistance () const
  {
    return merge_distance_;
  }

  /** \brief A line that turns by more than this angle (radians) between the chords over
    * the corner reach before and after a point gets a node there (step 3b), so a corner
    * is a node whether or not the short crease meeting it there was resolved. Default 60°
    * (1.0472: a box corner turns by ~90° over the default reach of 2 R, a circular arc
    * of radius r by 2 R / r, so arcs of radius above ~2 R never get corners); 0 disables
    * corners. */
  void
  setCornerAngle (float angle)
  {
    corner_angle_ = angle;
  }
  float
  getCornerAngle () const
  {
    return corner_angle_;
  }

  /** \brief Arc length of the chords that measure a corner's turn, and the least distance
    * between two corners or a corner and a line end. 0 (default) = 2 R (the thinned line
    * is rounded over about R at a corner, and cut short where a crease of the other kind
    * meets it: chords of R measure a reveal's 90° corner as 58°-63°). */
  void
  setCornerReach (float length)
  {
    corner_reach_ = length;
  }
  float
  getCornerReach () const
  {
    return corner_reach_;
  }

  /** \brief Build the graph.
    * \param[out] graph the feature graph (cleared on failure)
    * \return false (with PCL_ERROR) when no skeleton is set or it is inconsistent. */
  bool
  compute (FeatureGraph& graph);

  /** \brief The values in force during the last compute (defaults resolved). */
  float
  getUsedMinEdgeLength () const
  {
    return used_min_edge_length_;
  }
  float
  getUsedTangentLength () const
  {
    return used_tangent_length_;
  }
  float
  getUsedBridgeLength () const
  {
    return used_bridge_length_;
  }
  float
  getUsedStepMergeDistance () const
  {
    return used_merge_distance_;
  }

  const std::string&
  getClassName () const
  {
    return name_;
  }

private:
  CreaseSkeleton::ConstPtr skeleton_;
  float min_edge_length_;
  float tangent_length_;
  float join_distance_;
  bool refine_nodes_;
  int smoothing_iterations_;
  float resolution_;
  float bridge_length_;
  float merge_distance_;
  float corner_angle_;
  float corner_reach_;
  float tangent_resolutions_;
  float used_min_edge_length_;
  float used_tangent_length_;
  float used_bridge_length_;
  float used_merge_distance_;
  std::string name_;
};

/** \brief A skeleton for crease lines produced elsewhere (e.g. the semi-supervised §4.3
  * path): points of each line are linked to the points of the same line within radius.
  * \param[in] cloud point positions
  * \param[in] curvature signed curvature, same size as cloud
  * \param[in] lines point indices of each line (thinned, one point wide)
  * \param[in] kinds +1 / -1 per line
  * \param[in] radius the neighbourhood radius linking consecutive line points
  * \param[out] skeleton the result (cleared when the inputs are inconsistent)
  * \return false when sizes do not match or radius <= 0. Defined in
  * impl/feature_graph.hpp; src/features/feature_graph.cpp instantiates it for PointXYZ,
  * PointXYZI, PointXYZRGB, PointXYZRGBA, PointNormal, PointXYZRGBNormal, PointXYZINormal
  * (PCL_SUBSYM_INSTANTIATE_buildCreaseSkeleton). The skeleton has no centres.
  * \note Berner et al. 2011, §4.3 (feature graphs from other line sources). */
template <typename PointT>
bool
buildCreaseSkeleton (const pcl::PointCloud<PointT>& cloud, const pcl::PointCloud<SignedCurvature>& curvature,
                     const std::vector<pcl::PointIndices>& lines, const std::vector<int>& kinds, float radius,
                     CreaseSkeleton& skeleton);

} // namespace pcl_subsym

/** \brief Instantiate buildCreaseSkeleton for one point type. */
#define PCL_SUBSYM_INSTANTIATE_buildCreaseSkeleton(T)                                                                  \
  template bool pcl_subsym::buildCreaseSkeleton<T> (                                                                   \
      const pcl::PointCloud<T>&, const pcl::PointCloud<pcl_subsym::SignedCurvature>&,                                  \
      const std::vector<pcl::PointIndices>&, const std::vector<int>&, float, pcl_subsym::CreaseSkeleton&);
