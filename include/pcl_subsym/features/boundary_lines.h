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
  * neighbours' centroid. sides is empty or one BorderSide per point: each line is cut
  * into runs of one side (after a majority filter over 7 vertices); occluding runs are
  * ridges (kind +1), shadow runs are dropped, open runs stay borders (kind 0) with
  * keep_open and are dropped without it. Without sides every line is a border. Runs
  * and lines shorter than min_vertices are dropped. Returns the skeleton (kmax 0, no
  * centres). */
void
traceBoundaries (const std::vector<Eigen::Vector3f>& positions, const std::vector<Eigen::Vector3f>& normals,
                 const std::vector<Eigen::Vector3f>& inward, const std::vector<char>& boundary,
                 const std::vector<signed char>& sides, bool keep_open, float step, int min_vertices,
                 float radius, CreaseSkeleton& skeleton);

} // namespace detail

/** \brief What lies across the gap of a boundary point (BoundaryLines::getBoundarySides). */
enum BorderSide : signed char
{
  /** Nothing off the tangent plane: the surface ends (the edge of the scan, glass that
    * returned nothing). */
  kOpenBorder = 0,
  /** The surface across the gap lies behind: the point is on the near edge of a step
    * whose other face the scanner did not see (a wall's edge above a hidden reveal). The
    * crease hidden there is convex. */
  kOccludingEdge = 1,
  /** The surface across the gap lies in front: the point is on the edge of a shadow,
    * where a nearer part hid this surface from the scanner. Nothing of the shape is
    * there, and where it lies depends on the scanner's position. */
  kShadowEdge = -1
};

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
  *  4. Sides (setClassifySides, off by default). A gap in a scan is either where the
  *     surface ends or where a nearer part hid it from the scanner, and a hidden part
  *     leaves two borders: the near part's edge (occluding) and the shadow's edge on the
  *     surface behind. Across the gap of each boundary point (its neighbours within the
  *     across radius, default 3 search radii, whose tangential offset lies within 45° of
  *     the gap direction), points more than a quarter search radius behind the tangent
  *     plane make an occluding edge and points as far in front a shadow edge, when they
  *     outnumber the other side two to one (at least 3); else the border is open. Normals
  *     must face the scanner (outward). Each line is cut where its side changes (a
  *     majority filter over 7 vertices first), and each run is a line of its own: an
  *     occluding run is the convex crease it hides (kind +1, a ridge), a
  *     shadow line is dropped (where it lies changes from copy to copy with the angle to
  *     the scanner), and an open run stays a border (kind 0) unless
  *     setKeepOpenBorders is off: most open borders of a facade scan are where the scan
  *     stopped, which is no feature of the shape, and their jagged outline breaks into
  *     corner nodes whose straight pieces match one another.
  *
  * The result is a CreaseSkeleton whose kinds are 0 (border) or +1 (occluding edge) and
  * whose kmax are 0, with its radius set to the search radius. Not thread-safe while
  * computing.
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

  /** \brief Tell occluding edges and shadow edges from open borders (default false;
    * see the class comment). Off, every line is a border of kind 0. */
  void
  setClassifySides (bool classify)
  {
    classify_sides_ = classify;
  }
  bool
  getClassifySides () const
  {
    return classify_sides_;
  }

  /** \brief With setClassifySides: keep the open borders as lines of kind 0 (default
    * true; see the class comment). Without the side test every line is kept. */
  void
  setKeepOpenBorders (bool keep)
  {
    keep_open_ = keep;
  }
  bool
  getKeepOpenBorders () const
  {
    return keep_open_;
  }

  /** \brief Radius within which the side test looks across the gap; 0 (default) = 3
    * search radii (a shadow is as wide as the hidden step is deep, times the tangent of
    * the scanner's angle to the surface). */
  void
  setAcrossRadius (float radius)
  {
    across_radius_ = radius;
  }
  float
  getAcrossRadius () const
  {
    return across_radius_;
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

  /** \brief Per input point: its BorderSide where the boundary test fired, else
    * kOpenBorder (last extract; all kOpenBorder without setClassifySides). */
  const std::vector<signed char>&
  getBoundarySides () const
  {
    return sides_;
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
  bool classify_sides_;
  bool keep_open_;
  float across_radius_;
  unsigned int threads_;
  std::vector<char> boundary_;
  std::vector<signed char> sides_;
  std::string name_;
};

/** \brief One skeleton of the lines of both (b's ids after a's). centres are kept when
  * either has them (positions stand in for the other's); the radius is a's, else b's. */
CreaseSkeleton
mergeSkeletons (const CreaseSkeleton& a, const CreaseSkeleton& b);

} // namespace pcl_subsym

/** \brief Instantiate BoundaryLines for one point type and one normal type. */
#define PCL_SUBSYM_INSTANTIATE_BoundaryLines(T, NT) template class pcl_subsym::BoundaryLines<T, NT>;
