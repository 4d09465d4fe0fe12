/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The feature graph of the semi-supervised mode (Berner et al. 2011, §4.3): feature
 * points found by the clicked examples' descriptor model, joined along the geodesic
 * Voronoi dual.
 */
#pragma once

#include <pcl_subsym/features/feature_graph.h>
#include <pcl_subsym/features/seeded_graph_parameters.h>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace pcl_subsym
{

/** \brief What SeededFeatureGraph::compute produces. */
struct SeededGraphResult
{
  /** \brief Nodes = feature points (the clicked ones first, example by example), edges =
    * the geodesic paths between nodes whose Voronoi cells touch (kind 0, curvature 0,
    * polylines and indices on the input cloud); attributes updated. */
  FeatureGraph graph;
  /** \brief example_nodes[e][k]: the node of the k-th click of example e. */
  std::vector<std::vector<int>> example_nodes;
  /** \brief Per node: the clicked types (k) whose model it fits (Mahalanobis at most the
    * bound), and its smallest Mahalanobis distance over the types. */
  std::vector<std::vector<int>> node_types;
  std::vector<float> node_mahalanobis;
  /** \brief Per node: the surface normal at the pattern's scale (least-variance direction of the
    * working points within 2 R, oriented like their normals). */
  std::vector<Eigen::Vector3f> node_normals;
  /** \brief Working points, candidates before suppression, σ_descr per type. */
  std::size_t samples = 0;
  std::size_t candidates = 0;
  std::vector<double> sigma;
};

/** \brief SeededFeatureGraph builds the semi-supervised mode's feature graph from the
  * points a user clicked on a few examples of a repeated part.
  *
  * Steps (Berner et al. 2011, §4.3):
  *  1. a working subsample of the cloud (sample_spacing; the descriptors and the
  *     geodesics need the cloud's shape, not its every point);
  *  2. the IntrinsicDescriptorEstimation descriptor of every working point, each value
  *     in units of its spread over the cloud and averaged over the working points
  *     within click_radius (single points of a random sampling scatter the histogram
  *     bins by where their neighbours fell; a click is no more precise);
  *  3. per clicked type k (the k-th click of every example; with pool_types, all clicks
  *     for every type): a PCA model of the descriptors of the working points within
  *     click_radius of its clicks, mean μ_k and covariance C_k, plus σ_descr² I,
  *     σ_descr = max(sigma_scale × sqrt(trace C_k / D), sigma_floor) with D the
  *     descriptor's size (the examples' own spread per value; the paper has the user
  *     tune it until false positives appear, which a batch tool cannot ask for);
  *  4. every working point within Mahalanobis max_mahalanobis of some type's model is a
  *     candidate; non-maximum suppression keeps the candidates whose smallest
  *     Mahalanobis distance is the least within suppression_radius (the clicked points
  *     are kept first and suppress the candidates near them);
  *  5. regions grow from all feature points at once (multi-source Dijkstra on the
  *     working points' k-nearest-neighbour graph: geodesic Voronoi cells), and two
  *     feature points are joined where their cells touch (the dual triangulation); the
  *     edge is the geodesic path through the cheapest crossing of the two cells.
  *
  * addGeodesicEdge joins two nodes that are not neighbours in the dual (a clicked
  * pattern needs its own edges even where another feature point's cell lies between two
  * of its points); addNode adds a node at a working point.
  *
  * Holds a shared reference to the input cloud and, after compute, its working graph;
  * not thread-safe while computing.
  * \note Berner et al. 2011, §4.3.
  */
class SeededFeatureGraph
{
public:
  using Ptr = std::shared_ptr<SeededFeatureGraph>;
  using ConstPtr = std::shared_ptr<const SeededFeatureGraph>;
  using Cloud = pcl::PointCloud<pcl::PointNormal>;

  SeededFeatureGraph ();

  /** \brief The cloud with unit normals. */
  void
  setInputCloud (const Cloud::ConstPtr& cloud)
  {
    cloud_ = cloud;
  }
  /** \brief The clicks: seeds[e][k] = the cloud index of the k-th click of example e
    * (at least 2 examples of the same count, at least 3 each). */
  void
  setSeeds (const std::vector<std::vector<int>>& seeds)
  {
    seeds_ = seeds;
  }
  void
  setParameters (const SeededGraphParameters& p)
  {
    params_ = p;
  }
  const SeededGraphParameters&
  getParameters () const
  {
    return params_;
  }

  /** \brief Build the graph.
    * \param[out] result the graph and its feature points (cleared first)
    * \return false (PCL_ERROR, result cleared) on missing or inconsistent input. */
  bool
  compute (SeededGraphResult& result);

  /** \brief Add to graph an edge along the geodesic path between two of its nodes,
    * searched no farther than max_length (after compute, on the graph it returned).
    * With update false the graph's attributes are left for the caller to update (once,
    * after adding many edges: FeatureGraph::updateAttributes with getTangentLength ()).
    * \return the new edge's id, or -1 when no path within max_length exists. */
  int
  addGeodesicEdge (FeatureGraph& graph, int node_a, int node_b, double max_length, bool update = true) const;

  /** \brief The tangent length the graph's attributes are computed with (R). */
  float
  getTangentLength () const
  {
    return static_cast<float> (params_.descriptor_radius);
  }

  /** \brief Add to graph a node at the working point nearest to position (after
    * compute, on the graph it returned); its normal is not recorded anywhere.
    * \return the new node's id, or -1 before compute. */
  int
  addNode (FeatureGraph& graph, const Eigen::Vector3f& position) const;

  /** \brief Add to graph an edge from node_a to node_b along the given polyline (its
    * first and last points are replaced by the nodes' positions; every point's index is
    * its nearest working point's). The graph's attributes are left for the caller to
    * update, as with addGeodesicEdge (…, false).
    * \return the new edge's id, or -1 before compute, on bad nodes, or when the
    * polyline's inner points lie on average farther than max_offset from the working
    * points (it does not run on the surface). */
  int
  addPolylineEdge (FeatureGraph& graph, int node_a, int node_b, const std::vector<Eigen::Vector3f>& polyline,
                   double max_offset) const;

  /** \brief The working subsample (after compute; null before). */
  Cloud::ConstPtr
  getWorkingCloud () const;

  /** \brief The kd-tree over the working subsample (after compute; null before). */
  pcl::search::KdTree<pcl::PointNormal>::ConstPtr
  getWorkingSearch () const;

  const std::string&
  getClassName () const
  {
    return name_;
  }

private:
  /** Working point of every graph node and the working graph (after compute). */
  struct Working;
  Cloud::ConstPtr cloud_;
  std::vector<std::vector<int>> seeds_;
  SeededGraphParameters params_;
  std::shared_ptr<Working> work_;
  std::string name_;
};

} // namespace pcl_subsym
