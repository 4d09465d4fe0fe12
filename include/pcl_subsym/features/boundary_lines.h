/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Border lines: where a scanned surface ends (a window whose glass returned nothing, a
 * recess whose reveals the scanner did not see, the edge of the scan) the surface's
 * boundary is as much a feature line as a crease is. BoundaryLines finds the boundary
 * points with pcl::BoundaryEstimation and traces them into one-point-wide lines, as a
 * CreaseSkeleton of kind 0 that FeatureGraphExtraction takes like crease lines (merged
 * with them by mergeSkeletons).
 */
#pragma once

#include <pcl_subsym/features/feature_graph.h>
#include <pcl_subsym/threads.h>

#include <pcl/pcl_base.h>
#include <pcl/point_cloud.h>
#include <pcl/search/search.h>

#include <Eigen/Core>

#include <string>
#include <vector>

namespace pcl_subsym
{
namespace detail
{

/** \brief The non-template core of BoundaryLines: trace the flagged boundary points of a
  * cloud into lines. positions, normals, inward and boundary have one entry per point;
  * inward is the unit direction (in the tangent plane) from the point towards its
  * neighbours' centroid. Returns the skeleton (kinds and kmax 0, no centres). */
void
traceBoundaries (const std::vector<Eigen::Vector3f>& positions, const std::vector<Eigen::Vector3f>& normals,
                 const std::vector<Eigen::Vector3f>& inward, const std::vector<char>& boundary, float step,
                 int min_vertices, float radius, CreaseSkeleton& skeleton);

} // namespace detail

/** \brief Border lines of a point cloud: its boundary points (pcl::BoundaryEstimation),
  * traced into polylines with one vertex about every step, closed where they come back
  * to their start.
  *
  * Algorithm:
  *  1. A point is a boundary point when the largest angular gap between its neighbours
  *     within the search radius, projected into its tangent plane, exceeds the angle
  *     threshold (pcl::BoundaryEstimation). On a surface sampled at spacing h, a point
  *     at distance d from a straight border has a gap of 2 acos(d / r), so the threshold
  *     sets the width of the band of boundary points: the default 126° keeps d < 0.45 r.
  *     A sharp crease passes that test too (the other face projects onto the crease
  *     line, so the gap beyond it is empty); a boundary point with more than 1 in 20
  *     (and at least 2) of its neighbours farther than a quarter radius from its tangent
  *     plane is on a crease, not a border, and is dropped. One radius search per point
  *     serves both, in an OpenMP loop.
  *  2. Tracing: the lowest-index unclaimed boundary point seeds a line; the line runs
  *     along n × (inward direction), each step to the unclaimed boundary point nearest
  *     the point one step ahead, between half a step and 2.5 steps away and within 110°
  *     of the line's direction (a box-shaped hole turns by 90° at its corners), else
  *     across a gap of up to 4.5 steps straight on (within 30°). Each vertex claims the
  *     boundary points of its cross-section (half a step along, 1.2 steps across), so
  *     the band across the border gives one line. The line is traced both ways from its
  *     seed, and closed when it comes back within 2.5 steps of its seed.
  *  3. Line ends within 4.5 steps of each other that point at each other (within 60°)
  *     are joined, closest first (a walk stops where the random band leaves no point in
  *     its reach; a line seeded later runs on from there); a line whose ends meet is
  *     closed. Lines with fewer than the minimum number of vertices are dropped (isolated
  *     boundary points of a random sampling, small gaps).
  *
  * The result is a CreaseSkeleton whose kinds are 0 (border) and whose kmax are 0, with
  * its radius set to the search radius. Not thread-safe while computing.
  */
template <typename PointT, typename NormalT>
class BoundaryLines : public pcl::PCLBase<PointT>
{
public:
  using Ptr = std::shared_ptr<BoundaryLines<PointT, NormalT>>;
  using ConstPtr = std::shared_ptr<const BoundaryLines<PointT, NormalT>>;
  using NormalCloudConstPtr = typename pcl::PointCloud<NormalT>::ConstPtr;
  using SearchPtr = typename pcl::search::Search<PointT>::Ptr;

  BoundaryLines ();

  /** \brief Normals of the input cloud (same size). */
  void
  setInputNormals (const NormalCloudConstPtr& normals)
  {
    normals_ = normals;
  }
  NormalCloudConstPtr
  getInputNormals () const
  {
    return normals_;
  }

  /** \brief Search structure on the input cloud; a kd-tree is built when none is set. */
  void
  setSearchMethod (const SearchPtr& tree)
  {
    tree_ = tree;
  }
  SearchPtr
  getSearchMethod () const
  {
    return tree_;
  }

  /** \brief Radius of the boundary test (required, > 0): about 3 spacings, so that an
    * interior point of a random sampling has ~30 neighbours and almost never a gap above
    * the threshold. */
  void
  setRadiusSearch (float radius)
  {
    radius_ = radius;
  }
  float
  getRadiusSearch () const
  {
    return radius_;
  }

  /** \brief Largest angular gap (radians) above which a point is a boundary point
    * (default 2.2, 126°). */
  void
  setAngleThreshold (float angle)
  {
    angle_ = angle;
  }
  float
  getAngleThreshold () const
  {
    return angle_;
  }

  /** \brief Distance between consecutive line vertices; 0 (default) = half the radius. */
  void
  setStep (float step)
  {
    step_ = step;
  }
  float
  getStep () const
  {
    return step_;
  }

  /** \brief Lines with fewer vertices are dropped (default 8: a border shorter than
    * about 7 steps, 3.5 radii, is below what the radius resolves). */
  void
  setMinVertices (int count)
  {
    min_vertices_ = count;
  }
  int
  getMinVertices () const
  {
    return min_vertices_;
  }

  /** \brief Threads of the boundary test (0 = all cores; default 1). The result does
    * not depend on it. */
  void
  setNumberOfThreads (unsigned int threads)
  {
    threads_ = threadCount (threads);
  }

  /** \brief Find and trace the border lines.
    * \param[out] skeleton the lines (cleared on failure)
    * \return false (with PCL_ERROR) without input, normals of another size, or a radius
    * that is not positive. */
  bool
  extract (CreaseSkeleton& skeleton);

  /** \brief Per input point: 1 where the boundary test fired (last extract). */
  const std::vector<char>&
  getBoundaryFlags () const
  {
    return boundary_;
  }

  const std::string&
  getClassName () const
  {
    return name_;
  }

protected:
  using pcl::PCLBase<PointT>::input_;
  using pcl::PCLBase<PointT>::indices_;
  using pcl::PCLBase<PointT>::initCompute;
  using pcl::PCLBase<PointT>::deinitCompute;

  NormalCloudConstPtr normals_;
  SearchPtr tree_;
  float radius_;
  float angle_;
  float step_;
  int min_vertices_;
  unsigned int threads_;
  std::vector<char> boundary_;
  std::string name_;
};

/** \brief One skeleton of the lines of both (b's ids after a's). centres are kept when
  * either has them (positions stand in for the other's); the radius is a's, else b's. */
CreaseSkeleton
mergeSkeletons (const CreaseSkeleton& a, const CreaseSkeleton& b);

} // namespace pcl_subsym

/** \brief Instantiate BoundaryLines for one point type and one normal type. */
#define PCL_SUBSYM_INSTANTIATE_BoundaryLines(T, NT) template class pcl_subsym::BoundaryLines<T, NT>;
