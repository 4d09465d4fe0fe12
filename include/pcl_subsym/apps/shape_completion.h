/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Shape completion (Berner et al. 2011, §5): a partial instance is projected onto its
 * group's subspace from the part that is there, and the reference geometry, deformed
 * to the fitted shape, fills the part that is not.
 */
#pragma once

#include <pcl_subsym/apps/instance_map.h>
#include <pcl_subsym/apps/instance_processing.h>
#include <pcl_subsym/point_types.h>

#include <pcl/point_cloud.h>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace pcl_subsym
{

/** \brief What one ShapeCompletion::process did. */
struct CompletionStatistics
{
  /** \brief Groups with a subspace model (at least two complete instances). */
  int groups = 0;
  /** \brief Instances tested, completed (points added), and whose partial fit failed. */
  int instances = 0;
  int completed = 0;
  int failed = 0;
  /** \brief Points added. */
  std::size_t points_added = 0;
  /** \brief Per completed instance: label, missing fraction of its model, RMS of the
    * partial fit over the observed points (absolute), Mahalanobis distance of β. */
  struct Instance
  {
    std::uint32_t label = 0;
    double missing_fraction = 0.0;
    double fit_rms = 0.0;
    double mahalanobis = 0.0;
    std::size_t added = 0;
  };
  std::vector<Instance> per_instance;
};

/** \brief ShapeCompletion fills the missing parts of partial instances from their
  * group's shape space.
  *
  * For each group of the labels (setLabels: labels.pcd's fields, u v w in the input's
  * frame) with a reference instance:
  *  1. the reference's points (their u v w) are the base geometry b; every instance i
  *     gets the smooth map g_i: reference → instance fitted to its correspondences
  *     (fitInstanceMap), and g_i(b) is its shape in correspondence with b;
  *  2. a base point is missing on instance i when no input point lies within
  *     setHoleDistance () of g_i(b_k); instances missing less than
  *     setMinMissingFraction () of the base are complete and become the examples of a
  *     dense subspace model (SubspaceModel: Procrustes + PCA, the paper's 10 % rule);
  *  3. every other instance is projected onto the model from its observed points alone
  *     (SubspaceModel::projectPartial: rigid pose and coefficients by least squares under
  *     the model's prior), and its fitted shape T (b0 + Bβ) is the completed instance;
  *  4. the fitted shape's points with no input point within the hole distance are added,
  *     with the reference normal carried by g_i's Jacobian.
  * A group with fewer than two complete instances has no model: its partial instances
  * are filled from g_i(b) itself (the map's smooth extrapolation). A partial fit whose
  * RMS over the observed points exceeds the hole distance is rejected (nothing added).
  * Output: the input cloud (all points, in order, unchanged) followed by the added
  * points (x y z, the normal where PointT has one; other fields zero);
  * getAddedLabels () gives the instance label of each added point.
  * Holds shared pointers to its inputs; one process () at a time per object.
  * \note Berner et al. 2011, §5 ("Shape completion")
  */
template <typename PointT>
class ShapeCompletion : public InstanceProcessing<PointT>
{
public:
  using Ptr = std::shared_ptr<ShapeCompletion<PointT>>;
  using ConstPtr = std::shared_ptr<const ShapeCompletion<PointT>>;
  using PointCloud = pcl::PointCloud<PointT>;
  using Base = InstanceProcessing<PointT>;
  using Base::input_;
  using Base::labels_;
  using Base::references_;
  using Base::threads_;
  using typename Base::LabelCloud;

  ShapeCompletion ();

  /** \brief A model point is missing when no input point is within this distance
    * (absolute, > 0; the tool uses 2 mean spacings). */
  void
  setHoleDistance (double distance)
  {
    hole_distance_ = distance;
  }
  double
  getHoleDistance () const
  {
    return (hole_distance_);
  }

  /** \brief Instances missing less than this fraction of the base are complete
    * (default 0.05). */
  void
  setMinMissingFraction (double fraction)
  {
    min_missing_ = fraction;
  }
  double
  getMinMissingFraction () const
  {
    return (min_missing_);
  }

  /** \brief At most this many base points per group (an even stride through the
    * reference's points; default 20000). */
  void
  setMaxBasePoints (std::size_t n)
  {
    max_base_ = n;
  }

  /** \brief Options of the instance maps. */
  void
  setMapOptions (const InstanceMapOptions& options)
  {
    map_options_ = options;
  }

  /** \brief Instance label of each added point (output rows after the input's). */
  const std::vector<std::uint32_t>&
  getAddedLabels () const
  {
    return (added_labels_);
  }

  /** \brief What the last process () did. */
  const CompletionStatistics&
  getStatistics () const
  {
    return (stats_);
  }

protected:
  void
  performProcessing (PointCloud& output) override;

private:
  double hole_distance_;
  double min_missing_;
  std::size_t max_base_;
  InstanceMapOptions map_options_;
  std::vector<std::uint32_t> added_labels_;
  CompletionStatistics stats_;
};

} // namespace pcl_subsym

#ifdef PCL_NO_PRECOMPILE
#include <pcl_subsym/apps/impl/shape_completion.hpp>
#endif
