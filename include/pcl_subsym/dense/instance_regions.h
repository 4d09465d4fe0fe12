/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Stage 8, first half: the dense points enclosed by each matched crease pattern
 * ("We cut out the dense geometry S0 enclosed by the source graph", Berner et al. 2011,
 * §4.2), with every point given to at most one instance.
 */
#pragma once

#include <pcl/PointIndices.h>
#include <pcl/pcl_base.h>
#include <pcl/point_cloud.h>

#include <Eigen/Core>

#include <memory>
#include <string>
#include <vector>

namespace pcl_subsym
{

/** \brief How one instance's enclosing region was built (see InstanceRegionExtraction). */
struct InstanceRegionFrame
{
  /** \brief Centroid of the outline, unit axis (the "up" of the pattern) and the two
    * in-plane axes. */
  Eigen::Vector3d centre = Eigen::Vector3d::Zero ();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ ();
  Eigen::Vector3d u = Eigen::Vector3d::UnitX ();
  Eigen::Vector3d v = Eigen::Vector3d::UnitY ();
  /** \brief Convex hull of the outline projected on (u, v), counter-clockwise. */
  std::vector<Eigen::Vector2d> hull;
  /** \brief Range of the outline along the axis (relative to the centre), before the
    * depth extension. */
  double depth_min = 0.0;
  double depth_max = 0.0;
  /** \brief The depth extension in force, and the hull's minimum width. */
  double depth_extension = 0.0;
  double min_width = 0.0;
  /** \brief False when the outline was unusable (fewer than 3 finite points, or all on
    * a line in the projection); the region is then empty. */
  bool valid = false;

  /** \brief True when q lies in the region's prism: its projection within margin of the
    * hull (inside, or outside by at most margin) and its height within the depth range
    * extended by depth_extension. Always false for an invalid frame. */
  bool
  contains (const Eigen::Vector3d& q, double margin) const;
};

namespace detail
{

/** \brief Parameters of the non-template core of InstanceRegionExtraction. */
struct InstanceRegionParameters
{
  float margin = 0.0f;
  float depth_extension_fraction = 0.25f;
  float min_axis_agreement = 0.3f;
  int threads = 0;
};

/** \brief The algorithm of InstanceRegionExtraction on plain arrays.
  * \param[in] positions the cloud's positions (non-finite ones are never selected)
  * \param[in] normals unit normals per position (may be empty: the axis then comes from
  *            the outline's PCA)
  * \param[in] candidates the cloud indices that may be selected (ascending)
  * \param[in] outlines per instance a 3×m outline (NaN columns skipped)
  * \param[in] params margin, depth extension, thread count
  * \param[out] regions per instance its selected indices, ascending
  * \param[out] frames per instance its frame */
void
extractInstanceRegions (const std::vector<Eigen::Vector3f>& positions, const std::vector<Eigen::Vector3f>& normals,
                        const std::vector<int>& candidates, const std::vector<Eigen::Matrix3Xd>& outlines,
                        const InstanceRegionParameters& params, std::vector<pcl::PointIndices>& regions,
                        std::vector<InstanceRegionFrame>& frames);

/** \brief Convex hull of 2D points (Andrew's monotone chain), counter-clockwise, without
  * collinear points; fewer than 3 distinct points give them back as they are. */
std::vector<Eigen::Vector2d>
convexHull2D (std::vector<Eigen::Vector2d> points);

/** \brief Signed distance of q to a convex counter-clockwise polygon: negative inside
  * (minus the distance to the nearest edge), positive outside. */
double
signedDistanceToConvexPolygon (const std::vector<Eigen::Vector2d>& polygon, const Eigen::Vector2d& q);

} // namespace detail

/** \brief InstanceRegionExtraction cuts out, for each detected instance, the dense points
  * its matched crease pattern encloses — the patch S0 that the dense correspondence stage
  * warps from instance to instance (Berner et al. 2011, §4.2, "we cut out the dense
  * geometry enclosed by the source graph").
  *
  * An instance is given by an outline: points on its crease lines (e.g. the arc-length
  * samples of its matched graph edges, completed by the fitted subspace model where a
  * partial match misses some). The paper does not say how "enclosed" is decided; we use a
  * prism, which needs no surface connectivity and works on raw point clouds:
  *  - the axis is the outline's smallest principal axis when the outline is flat (its
  *    smallest principal variance below half the middle one: a window's rim and glass
  *    loops, a rosette), oriented along the mean of the surface normals at the outline
  *    points (the cloud point nearest to each). Otherwise (a key whose height is close to
  *    its width) it is that mean normal itself: around a closed crease loop the sideways
  *    parts of the normals cancel and the mean points out of the pattern's surface. When
  *    the mean is shorter than setMinAxisAgreement () (no prevailing direction), or there
  *    are no normals, the principal axis is used anyway;
  *  - the outline is projected on the plane orthogonal to the axis and its 2D convex hull
  *    taken; a point belongs to the instance when its projection lies inside the hull
  *    grown by the margin, and its height along the axis lies within the outline's height
  *    range extended by max(margin, fraction × the hull's minimum width) on both sides
  *    (so a bump whose only creases run around its foot keeps its top);
  *  - a point inside several instances' prisms goes to the one it lies deepest in (the
  *    smallest signed distance to the hull; ties to the lower instance index).
  * Convex hulls over-include for strongly non-convex patterns (an L-shaped ornament
  * takes the notch of the L); the dense warp's data term is truncated, so such extra
  * points only cost labels, not correspondences.
  *
  * Holds shared pointers to its inputs; extract () is not thread-safe, the class uses
  * OpenMP internally (results do not depend on the thread count).
  *
  * \note Berner et al. 2011, §4.2
  */
template <typename PointT, typename PointNT = PointT>
class InstanceRegionExtraction : public pcl::PCLBase<PointT>
{
public:
  using Ptr = std::shared_ptr<InstanceRegionExtraction<PointT, PointNT>>;
  using ConstPtr = std::shared_ptr<const InstanceRegionExtraction<PointT, PointNT>>;
  using PointCloud = pcl::PointCloud<PointT>;
  using PointCloudN = pcl::PointCloud<PointNT>;
  using PointCloudNConstPtr = typename PointCloudN::ConstPtr;

  using pcl::PCLBase<PointT>::input_;
  using pcl::PCLBase<PointT>::indices_;
  using pcl::PCLBase<PointT>::initCompute;
  using pcl::PCLBase<PointT>::deinitCompute;

  InstanceRegionExtraction ()
    : margin_ (0.0)
    , depth_extension_fraction_ (0.25)
    , min_axis_agreement_ (0.3)
    , threads_ (0)
    , class_name_ ("InstanceRegionExtraction")
  {}

  /** \brief Normals of the input (optional; one per input point). */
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

  /** \brief One outline per instance, 3×m (NaN columns are skipped). */
  void
  setOutlines (const std::vector<Eigen::Matrix3Xd>& outlines)
  {
    outlines_ = outlines;
  }
  const std::vector<Eigen::Matrix3Xd>&
  getOutlines () const
  {
    return outlines_;
  }

  /** \brief Growth of the hull and minimum depth extension, absolute units (default 0).
    * The outline lies ON the crease lines that bound an instance, so the points of the
    * instance next to them project onto the hull's boundary give or take the outline's
    * own scatter: a margin of a crease-graph radius or so keeps them. */
  void
  setMargin (double margin)
  {
    margin_ = margin;
  }
  double
  getMargin () const
  {
    return margin_;
  }

  /** \brief Depth extension as a fraction of the hull's minimum width (default 0.25). */
  void
  setDepthExtensionFraction (double fraction)
  {
    depth_extension_fraction_ = fraction;
  }
  double
  getDepthExtensionFraction () const
  {
    return depth_extension_fraction_;
  }

  /** \brief Minimum length of the mean outline normal for it to be the axis (default 0.3). */
  void
  setMinAxisAgreement (double agreement)
  {
    min_axis_agreement_ = agreement;
  }
  double
  getMinAxisAgreement () const
  {
    return min_axis_agreement_;
  }

  /** \brief Threads (0 = all cores, the default). */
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

  /** \brief Cut out the regions.
    * \param[out] regions one entry per outline: the input indices it encloses, ascending
    * (empty for an unusable outline); cleared on failure (PCL_ERROR names the problem). */
  void
  extract (std::vector<pcl::PointIndices>& regions);

  /** \brief The frames of the last extract (), one per outline. */
  const std::vector<InstanceRegionFrame>&
  getFrames () const
  {
    return frames_;
  }

  const std::string&
  getClassName () const
  {
    return class_name_;
  }

protected:
  PointCloudNConstPtr normals_;
  std::vector<Eigen::Matrix3Xd> outlines_;
  double margin_;
  double depth_extension_fraction_;
  double min_axis_agreement_;
  unsigned int threads_;
  std::vector<InstanceRegionFrame> frames_;
  std::string class_name_;
};

} // namespace pcl_subsym

#ifdef PCL_NO_PRECOMPILE
#include <pcl_subsym/dense/impl/instance_regions.hpp>
#endif

/** \brief Instantiate InstanceRegionExtraction for a point type and a normal type. */
#define PCL_SUBSYM_INSTANTIATE_InstanceRegionExtraction(T, NT)                                                         \
  template class PCL_EXPORTS pcl_subsym::InstanceRegionExtraction<T, NT>;
