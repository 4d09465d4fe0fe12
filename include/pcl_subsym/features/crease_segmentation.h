/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Stage 3 of the pipeline: crease lines from signed principal curvature
 * (Berner et al. 2011, §4.1).
 */
#pragma once

#include <pcl_subsym/features/feature_graph.h>
#include <pcl_subsym/point_types.h>

#include <pcl/PointIndices.h>
#include <pcl/Vertices.h>
#include <pcl/pcl_base.h>
#include <pcl/point_cloud.h>
#include <pcl/search/search.h>

#include <string>
#include <vector>

namespace pcl_subsym
{
namespace detail
{

/** \brief Parameters of the non-template core of CreaseSegmentation. */
struct CreaseThinningParameters
{
  /** \brief Minimum number of points of a thresholded region. */
  int min_cluster_size = 5;
  /** \brief Spurs (free-end branches) shorter than this are pruned; <= 0 keeps all. */
  float min_branch_length = 0.0f;
  /** \brief Cosine of the end-cone half angle (see CreaseSegmentation). */
  float end_cone_cos = 0.866f;
  /** \brief Neighbourhood radius (recorded in the skeleton). */
  float radius = 0.0f;
};

/** \brief Everything CreaseSegmentation computes (non-template core output). */
struct CreaseThinningResult
{
  std::vector<pcl::PointIndices> regions;
  std::vector<int> region_kinds;
  std::vector<pcl::PointIndices> lines;
  std::vector<int> line_kinds;
  CreaseSkeleton::Ptr skeleton;
};

/** \brief The automatic |k_max| threshold (see CreaseSegmentation::setCurvatureThreshold).
  * \param[in] abs_kmax |k_max| of the valid points (reordered in place)
  * \return the threshold, or 0 when abs_kmax is empty */
float
automaticCreaseThreshold (std::vector<float>& abs_kmax, float mad_factor, float peak_fraction, float peak_quantile);

/** \brief Vertex adjacency (mesh edges) and open-border flags of a polygon mesh with n
  * vertices; polygons referring to vertices >= n are ignored. neighbours are sorted. */
void
meshAdjacency (std::size_t n, const std::vector<pcl::Vertices>& polygons, std::vector<std::vector<int>>& neighbours,
               std::vector<char>& border);

/** \brief Open-border flags of kept points from their radius neighbourhoods: the largest
  * angular gap between the neighbours projected on the neighbourhood's PCA plane exceeds
  * pi/2 (the rule of pcl::BoundaryEstimation). */
void
radiusBorderFlags (const std::vector<Eigen::Vector3f>& positions, const std::vector<int>& kept,
                   const std::vector<std::vector<int>>& neighbours, std::vector<char>& border, int threads);

/** \brief Parameters of the crease tracer (see CreaseSegmentation, tracing). */
struct TraceParameters
{
  /** \brief Radius of a probe: the candidates within it place the next vertex. */
  float radius = 0.0f;
  /** \brief Distance between consecutive vertices along a line. */
  float step = 0.0f;
  /** \brief Longest gap bridged where the line's direction carries on. */
  float gap = 0.0f;
  /** \brief A bridge needs the direction beyond the gap within this angle (radians). */
  float bridge_angle = 0.5236f;
  /** \brief A probe counts only candidates whose line direction is within this angle
    * (radians) of the line's. */
  float align_angle = 0.7854f;
  /** \brief A line ends where its direction turns by more than this in one step. */
  float max_turn = 0.7854f;
  /** \brief A probe finds the line when its weight (sum of |k_max| x fall-off) exceeds
    * this. */
  float min_weight = 0.0f;
  /** \brief A line ends (or a gap starts) where the largest |k_max| of a probe falls
    * below this fraction of the line's running strength. */
  float min_peak_ratio = 0.4f;
  /** \brief Half width across a line of the candidates each vertex claims. */
  float claim_width = 0.0f;
  /** \brief Candidates claimed by this line farther than this along it close a loop. */
  float loop_distance = 0.0f;
  /** \brief Threshold that seeds a line (the candidates are above the low threshold). */
  float high = 0.0f;
  /** \brief Smallest region of candidates that is traced. */
  int min_cluster_size = 5;
  /** \brief Lines shorter than this that touch no other line are dropped. */
  float min_length = 0.0f;
};

/** \brief Crease lines by tracing (the default algorithm of CreaseSegmentation).
  * \param[in] positions per cloud index
  * \param[in] kmax signed k_max per cloud index
  * \param[in] tangents per cloud index the line direction (normal x k_max direction), or
  *            zero where unknown (then the principal axis of the candidates around it)
  * \param[in] normals per cloud index the surface normal, or empty: with normals each
  *            vertex is placed where the members' tangent planes meet (see the tracer)
  * \param[in] kept candidate cloud indices (above the low threshold), ascending
  * \param[in] neighbours per candidate: cloud indices of its radius neighbours
  * \param[in] params the tracer's lengths and thresholds
  * \param[out] result regions, lines and skeleton (skeleton centres = positions = the
  *             traced vertices) */
void
traceCreases (const std::vector<Eigen::Vector3f>& positions, const std::vector<float>& kmax,
              const std::vector<Eigen::Vector3f>& tangents, const std::vector<Eigen::Vector3f>& normals,
              const std::vector<int>& kept, const std::vector<std::vector<int>>& neighbours,
              const TraceParameters& params, CreaseThinningResult& result);

/** \brief Regions, thinning and skeleton (the algorithm of CreaseSegmentation).
  * \param[in] positions per cloud index
  * \param[in] kmax signed k_max per cloud index
  * \param[in] kept cloud indices above the threshold, ascending
  * \param[in] neighbours per kept point: cloud indices of its graph neighbours (kept or
  *            not, itself excluded)
  * \param[in] border per kept point: on an open border of the surface */
void
thinCreases (const std::vector<Eigen::Vector3f>& positions, const std::vector<float>& kmax,
             const std::vector<int>& kept, const std::vector<std::vector<int>>& neighbours,
             const std::vector<char>& border, const CreaseThinningParameters& params, CreaseThinningResult& result);

} // namespace detail

/** \brief CreaseSegmentation extracts crease lines — one-point-wide lines along ridges and
  * valleys — from a cloud with signed principal curvatures (SignedCurvatureEstimation).
  *
  * Two algorithms (setTracing). By default the lines are TRACED (detail::traceCreases):
  * candidates above the low threshold of a hysteresis (setHysteresisRatio x τ, τ as in
  * step 1 below) in same-sign regions that reach τ are followed from the strongest seeds
  * along their crest; each step's probe keeps the candidates whose line direction
  * (normal x k_max direction) agrees with the line's and whose |k_max| is in the upper
  * half of the probe's (a soft non-maximum suppression across the crease), places the
  * vertex where their tangent planes meet in the cross-section, claims the cross-section
  * for the line, and bridges gaps up to setBridgeGap where the direction carries on; a
  * walk ends at another line (a link to its nearest vertex), where the crest fades, or on
  * a sharp turn. Each vertex stands for one input point, the nearest no other vertex took;
  * the skeleton's centres are the traced crest. This keeps lines whole on i.i.d.
  * (scanner-like) samplings, where the thinning below breaks them every few spacings.
  * With setTracing (false) the paper's erosion runs instead:
  *
  * Algorithm (Berner et al. 2011, §4.1, "threshold ..., keeping only points with large
  * absolute maximum curvature. Next, we apply a morphological erosion operation to shrink
  * the remaining area to thin lines and crossings"):
  *
  *  1. Threshold: a point is kept when |k_max| >= τ (finite position, curvature and, if
  *     normals are given, normal). τ is setCurvatureThreshold, or when that is 0 (the
  *     default) the automatic rule over |k_max| of all valid points
  *       b = Q_0.25 (the background level: at least a quarter of a surface is not crease),
  *       σ = max(1.4826 · median{ |x - b| : x <= Q_0.5 },  0.1 · b),
  *       τ = max( b + c · σ,  β · Q_q ):
  *     a crease point must be an outlier of the background (c robust standard deviations
  *     above it; the 0.1 · b floor stops a surface of constant curvature, e.g. a sphere,
  *     from being all crease), and reach at least a fraction β of the high quantile Q_q
  *     (on clean data only the sharp core of each crease is kept). The background is the
  *     lower quartile, not the median, so that shapes that are mostly crease bands (small
  *     parts, e.g. keyboard keys, at a coarse sampling) still work. Defaults c = 3,
  *     β = 0.3, q = 0.99. Scale invariant.
  *  2. Graph: the neighbourhood graph links points closer than the radius (setRadius;
  *     recommended about 2 grid spacings, the automatic default), or the mesh edges when
  *     polygons are given (setInputPolygons). Neighbour lists are computed once, for the
  *     kept points only.
  *  3. Regions: kept points are split by the sign of k_max (ridges k_max > 0, valleys
  *     k_max < 0); a region is a connected component of same-sign kept points. Regions
  *     smaller than setMinClusterSize are dropped.
  *  4. Thinning (distance-ordered homotopic erosion on the graph, after Pudney 1998):
  *     every region point gets a depth, its distance to the region's outside (the nearest
  *     graph neighbour that is not in the region, propagated along region edges by
  *     Dijkstra; the surface's open border is not a source, so lines run up to it).
  *     Points are then removed in order of increasing depth (ties: increasing |k_max|,
  *     then index; a priority queue in which a point is re-examined whenever a neighbour
  *     is removed) while they
  *       - are on the region's boundary: a graph neighbour outside the region, or on the
  *         surface's open border (pcl::BoundaryEstimation's rule: an angular gap > 90°
  *         between the neighbours projected on their PCA plane; mesh border edges with
  *         polygons);
  *       - are simple: the remaining region neighbours of p are non-empty and connected
  *         by paths of remaining region points, without p, inside the ball of radius
  *         2 x radius around p. Removal therefore never splits a line; cycles around holes
  *         narrower than ~2 radii (which a sampled 2-point-wide band is full of) are
  *         not kept, larger loops are;
  *       - are not line ends: p is an end when it has one remaining neighbour, or when all
  *         remaining neighbours lie in a cone of half angle setEndAngle (default 30°)
  *         around their mean direction m and their principal direction is within that
  *         angle of m (they line up ahead of p; a point beside a line sees its two line
  *         neighbours side by side and is not an end).
  *     The survivors are the medial line of the thresholded band, within half a spacing
  *     of the crease on clean data. Removed points never come back; the cost is
  *     O(n k log n) for n kept points with k neighbours.
  *  5. Spur pruning: a branch from a line end to a crossing shorter than
  *     setMinBranchLength (default 1 x radius: the one- or two-point spurs of a ragged
  *     band; longer branches are left to FeatureGraphExtraction, which first closes gaps
  *     between lines) is removed, and the crossing is thinned again; repeated up to three
  *     times. Lines that thin to a single point are dropped.
  *
  * Outputs: extract() gives one PointIndices per thinned line (connected thinned
  * component) with getLineKinds() (+1 ridge, -1 valley); getSkeleton() the thinned points
  * as a graph for FeatureGraphExtraction, with each point's region centre (the mean of
  * the region's points within the radius: on the crease, where the thinned point may sit
  * on either sampled side of it); getRegions() the thresholded regions before thinning;
  * getCreaseCloud() the thinned points as CreasePoint (edge = -1).
  *
  * Holds non-owning shared references to the input, normals, curvature and search
  * method (and a copy of the polygons); neighbour searches run on setNumberOfThreads
  * threads and the result does not depend on their number; one instance must not run
  * extract() from two threads at once.
  * \note Berner et al. 2011, §4.1
  *
  * \code
  * pcl_subsym::CreaseSegmentation<pcl::PointNormal, pcl::PointNormal> creases;
  * creases.setInputCloud (cloud);
  * creases.setInputNormals (cloud);
  * creases.setInputCurvature (k); // SignedCurvatureEstimation's output
  * creases.setRadius (2.1 * spacing);
  * std::vector<pcl::PointIndices> lines;
  * creases.extract (lines); // getLineKinds (): +1 ridge, -1 valley; getSkeleton () for the graph
  * \endcode
  */
template <typename PointT, typename PointNT = pcl::Normal, typename PointCurvatureT = SignedCurvature>
class CreaseSegmentation : public pcl::PCLBase<PointT>
{
public:
  using Ptr = std::shared_ptr<CreaseSegmentation<PointT, PointNT, PointCurvatureT>>;
  using ConstPtr = std::shared_ptr<const CreaseSegmentation<PointT, PointNT, PointCurvatureT>>;
  using PointCloud = pcl::PointCloud<PointT>;
  using PointCloudN = pcl::PointCloud<PointNT>;
  using PointCloudNConstPtr = typename PointCloudN::ConstPtr;
  /** \brief Per point its signed principal curvatures: kmax and the unit direction of
    * kmax (dx dy dz), as SignedCurvature and PointSignedCurvature have them. */
  using CurvatureCloud = pcl::PointCloud<PointCurvatureT>;
  using CurvatureCloudConstPtr = typename CurvatureCloud::ConstPtr;
  using KdTree = pcl::search::Search<PointT>;
  using KdTreePtr = typename KdTree::Ptr;

  using pcl::PCLBase<PointT>::input_;
  using pcl::PCLBase<PointT>::indices_;
  using pcl::PCLBase<PointT>::fake_indices_;
  using pcl::PCLBase<PointT>::initCompute;
  using pcl::PCLBase<PointT>::deinitCompute;

  CreaseSegmentation ();

  /** \brief Normals of the input (optional): points with a non-finite normal are skipped.
    * \param[in] normals one normal per input point */
  void
  setInputNormals (const PointCloudNConstPtr& normals)
  {
    normals_ = normals;
  }
  PointCloudNConstPtr
  getInputNormals () const
  {
    return normals_;
  }

  /** \brief Signed curvature of the input (required, one per input point).
    * \param[in] curvature e.g. from SignedCurvatureEstimation */
  void
  setInputCurvature (const CurvatureCloudConstPtr& curvature)
  {
    curvature_ = curvature;
  }
  CurvatureCloudConstPtr
  getInputCurvature () const
  {
    return curvature_;
  }

  /** \brief Search method for the radius graph (default: a pcl::search::KdTree). extract()
    * sets its input cloud (and indices) unless it is already built on them, so a tree
    * shared with the curvature estimation is not rebuilt. */
  void
  setSearchMethod (const KdTreePtr& tree)
  {
    search_ = tree;
  }
  KdTreePtr
  getSearchMethod () const
  {
    return search_;
  }

  /** \brief Mesh faces of the input: when non-empty the graph is the mesh's edges instead
    * of the radius graph, and the open border is the mesh's border (copied). */
  void
  setInputPolygons (const std::vector<pcl::Vertices>& polygons)
  {
    polygons_ = polygons;
  }
  const std::vector<pcl::Vertices>&
  getInputPolygons () const
  {
    return polygons_;
  }

  /** \brief Neighbourhood radius of the graph, absolute units. Recommended: about 2 grid
    * spacings h = sqrt(area / N), i.e. ~12 neighbours per point (1.8 h to 3 h work; below
    * ~1.6 h the thinned lines break up). In units of the mean NEAREST-neighbour distance,
    * which is ~0.75 h on blue-noise / jittered samples, that is ~2.7, not 2.
    * 0 (default) = automatic: 1.05 x the mean distance to the 12th nearest neighbour over
    * up to 2000 evenly strided points (2.1 h on a grid, ~2.7 mean NN distances on the
    * synthetic scenes), or 2 x the mean mesh edge length with polygons. */
  void
  setRadius (double radius)
  {
    radius_ = radius;
  }
  double
  getRadius () const
  {
    return radius_;
  }

  /** \brief Threshold τ on |k_max|, absolute (1 / length units). 0 (default) = automatic
    * (see the class description). */
  void
  setCurvatureThreshold (float threshold)
  {
    threshold_ = threshold;
  }
  float
  getCurvatureThreshold () const
  {
    return threshold_;
  }

  /** \brief c of the automatic threshold (robust standard deviations above the
    * background level), default 3. */
  void
  setAutoThresholdMadFactor (float c)
  {
    mad_factor_ = c;
  }
  float
  getAutoThresholdMadFactor () const
  {
    return mad_factor_;
  }

  /** \brief β of the automatic threshold (fraction of the high quantile), default 0.3. */
  void
  setAutoThresholdPeakFraction (float beta)
  {
    peak_fraction_ = beta;
  }
  float
  getAutoThresholdPeakFraction () const
  {
    return peak_fraction_;
  }

  /** \brief q of the automatic threshold (the high quantile), default 0.99. */
  void
  setAutoThresholdPeakQuantile (float q)
  {
    peak_quantile_ = q;
  }
  float
  getAutoThresholdPeakQuantile () const
  {
    return peak_quantile_;
  }

  /** \brief Regions with fewer thresholded points are dropped (default 5). */
  void
  setMinClusterSize (int size)
  {
    min_cluster_size_ = size;
  }
  int
  getMinClusterSize () const
  {
    return min_cluster_size_;
  }

  /** \brief Free-end branches shorter than this are pruned. 0 (default) = 1 x radius;
    * negative disables pruning. */
  void
  setMinBranchLength (float length)
  {
    min_branch_length_ = length;
  }
  float
  getMinBranchLength () const
  {
    return min_branch_length_;
  }

  /** \brief Half angle (radians) of the cone in which all remaining neighbours of a line
    * end lie (default 30° = 0.5236). */
  void
  setEndAngle (float angle)
  {
    end_angle_ = angle;
  }
  float
  getEndAngle () const
  {
    return end_angle_;
  }

  /** \brief Ratio of the low (continuation) threshold to τ in the hysteresis (default 0.5):
    * a point with |k_max| >= ratio x τ belongs to a crease when it is connected to one
    * with |k_max| >= τ. 1 = a single threshold. */
  void
  setHysteresisRatio (float ratio)
  {
    hysteresis_ = ratio;
  }
  float
  getHysteresisRatio () const
  {
    return hysteresis_;
  }

  /** \brief Trace the crease lines (default true) or thin the thresholded regions (the
    * paper's morphological erosion); see the class description. */
  void
  setTracing (bool trace)
  {
    tracing_ = trace;
  }
  bool
  getTracing () const
  {
    return tracing_;
  }

  /** \brief Longest gap a traced line bridges where its direction carries on. 0
    * (default) = 3 x radius (about two curvature fit radii). */
  void
  setBridgeGap (float gap)
  {
    bridge_gap_ = gap;
  }
  float
  getBridgeGap () const
  {
    return bridge_gap_;
  }

  /** \brief Threads for the neighbour searches (0 = all cores, the default). */
  void
  setNumberOfThreads (unsigned int threads)
  {
    threads_ = threads;
  }
  unsigned int
  getNumberOfThreads () const
  {
    return threads_;
  }

  /** \brief Segment and thin.
    * \param[out] lines one PointIndices (input cloud indices, ascending) per thinned line
    * (cleared on failure, with PCL_ERROR) */
  void
  extract (std::vector<pcl::PointIndices>& lines);

  /** \brief +1 (ridge) or -1 (valley) per line of the last extract(). */
  const std::vector<int>&
  getLineKinds () const
  {
    return result_.line_kinds;
  }

  /** \brief All thinned points of the last extract(), ascending. */
  pcl::PointIndices
  getThinnedIndices () const;

  /** \brief The thinned points as a graph, with their region centres (for
    * FeatureGraphExtraction); null when the last extract() failed or none ran. */
  CreaseSkeleton::ConstPtr
  getSkeleton () const
  {
    return result_.skeleton;
  }

  /** \brief The thresholded regions before thinning, and their kinds. */
  const std::vector<pcl::PointIndices>&
  getRegions () const
  {
    return result_.regions;
  }
  const std::vector<int>&
  getRegionKinds () const
  {
    return result_.region_kinds;
  }

  /** \brief The threshold and radius in force during the last extract(). */
  float
  getUsedCurvatureThreshold () const
  {
    return used_threshold_;
  }
  double
  getUsedRadius () const
  {
    return used_radius_;
  }

  /** \brief The thinned points as crease points (kind per line, edge = -1). */
  void
  getCreaseCloud (pcl::PointCloud<CreasePoint>& cloud) const;

  const std::string&
  getClassName () const
  {
    return class_name_;
  }

protected:
  /** \brief Validate inputs and parameters. */
  bool
  prepare ();

  PointCloudNConstPtr normals_;
  CurvatureCloudConstPtr curvature_;
  KdTreePtr search_;
  std::vector<pcl::Vertices> polygons_;
  double radius_;
  float threshold_;
  float mad_factor_;
  float peak_fraction_;
  float peak_quantile_;
  int min_cluster_size_;
  float min_branch_length_;
  float end_angle_;
  float hysteresis_;
  bool tracing_;
  float bridge_gap_;
  unsigned int threads_;

  float used_threshold_;
  double used_radius_;
  detail::CreaseThinningResult result_;
  std::string class_name_;
};

} // namespace pcl_subsym

#ifdef PCL_NO_PRECOMPILE
#include <pcl_subsym/features/impl/crease_segmentation.hpp>
#endif

/** \brief Instantiate CreaseSegmentation for a point type, a normal type and a curvature type. */
#define PCL_SUBSYM_INSTANTIATE_CreaseSegmentation(T, NT, CT)                                                           \
  template class PCL_EXPORTS pcl_subsym::CreaseSegmentation<T, NT, CT>;
