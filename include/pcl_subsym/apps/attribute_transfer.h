/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Attribute transfer (an application of the detection, §5): per-point values (colour,
 * intensity, a class id, …) painted on one instance are copied onto every other
 * instance of its group through the dense correspondences of labels.pcd.
 */
#pragma once

#include <pcl_subsym/point_types.h>

#include <pcl/point_cloud.h>
#include <pcl/types.h>

#include <Eigen/Core>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace pcl_subsym
{

/** \brief What one AttributeTransfer::transfer did, as a small value. */
struct AttributeTransferResult
{
  /** \brief Id of the source instance's group (-1 before a successful transfer). */
  int group = -1;
  /** \brief Source points the values were taken from (finite u v w and finite values). */
  std::size_t source_points = 0;
  /** \brief Instances of the group other than the source. */
  std::size_t target_instances = 0;
  /** \brief Points of those instances with a finite position and u v w. */
  std::size_t target_points = 0;
  /** \brief Target points that took a value from the source. */
  std::size_t changed = 0;
  /** \brief Target points whose nearest source point (in u v w) lies farther than the
    * maximum distance: they keep their own value. */
  std::size_t beyond_max_distance = 0;
};

/** \brief Copy per-point values from one instance of a symmetry group onto every other
  * instance of the group, through the dense correspondences.
  *
  * The input is a detection's labels cloud (the rows of labels.pcd: label, group, and
  * u v w, the point of the group's reference instance a point corresponds to, in the
  * frame of x y z) and a value matrix with one row per labels row and one column per
  * channel (intensity: 1 column; rgb: 3). Two points of different instances correspond
  * when their u v w are close, so each target point — a point of another instance of the
  * source's group — looks up the source points nearest to its own u v w
  * (FLANN's single-index k-d tree over the source points' u v w, the index
  * pcl::KdTreeFLANN builds, queried in batches) and takes
  *  - with k = 1 neighbour, the value of the nearest;
  *  - with k > 1 and averaging on (setAverage, the default), the inverse-distance
  *    weighted mean Σ v_i / d_i ÷ Σ 1 / d_i of the k nearest, channel by channel (a
  *    target whose u v w coincides with source points, d = 0, takes their mean);
  *  - with k > 1 and averaging off (categorical values: class ids, instance tags), the
  *    value row with the largest summed weight 1 / d_i among the k nearest (a weighted
  *    vote; ties go to the row of the nearer neighbour), so no value is made up.
  * Only neighbours within the maximum distance count; a target whose nearest source
  * point is farther than that (a part the source lacks: a hole, a partial instance)
  * keeps its own value. Rows outside the group, of the source itself, with label 0, or
  * with a non-finite position or u v w keep theirs; so do source rows whose values are
  * not finite, which are left out of the lookup.
  *
  * Colours may be averaged channel-wise (a mean of r g b lies between the colours it
  * mixes and only softens a pattern's edges); pass integer-coded categories with
  * averaging off.
  *
  * Holds a shared pointer to the labels; transfer is not thread-safe (it writes the
  * result), its own loop runs on setNumberOfThreads threads and gives the same output
  * for any thread count.
  * \note Berner et al. 2011, §5
  */
class AttributeTransfer
{
public:
  using Ptr = std::shared_ptr<AttributeTransfer>;
  using ConstPtr = std::shared_ptr<const AttributeTransfer>;
  /** \brief The labels cloud type (rows of labels.pcd). */
  using LabelCloud = pcl::PointCloud<PointInstanceLabel>;

  /** \brief Empty transfer: no labels, source label 0 (none), 1 neighbour, no distance
    * limit, averaging on, all cores. */
  AttributeTransfer ();

  /** \brief The detection's labels: one row per value row (labels.pcd's fields).
    * \param[in] labels label, group and u v w per point, u v w in the frame of x y z */
  void
  setLabels (const LabelCloud::ConstPtr& labels)
  {
    labels_ = labels;
  }
  /** \brief The labels cloud in use (may be null). */
  const LabelCloud::ConstPtr&
  getLabels () const
  {
    return labels_;
  }

  /** \brief The label of the source instance, whose values are copied (not 0).
    * \param[in] label an instance label of the labels cloud */
  void
  setSourceLabel (std::uint32_t label)
  {
    source_label_ = label;
  }
  /** \brief The source label in use. */
  std::uint32_t
  getSourceLabel () const
  {
    return source_label_;
  }

  /** \brief Number k of source points a target point takes its value from (k ≥ 1; the
    * vote costs O(k²) per target, so keep k small: 4–16).
    * \param[in] k 1 = the nearest source point, k > 1 = the weighted mean (or vote) of
    * the k nearest in u v w */
  void
  setNeighbours (int k)
  {
    neighbours_ = k;
  }
  /** \brief The number of neighbours in use. */
  int
  getNeighbours () const
  {
    return neighbours_;
  }

  /** \brief Largest distance, in u v w (the labels' units), from a target point's u v w
    * to a source point whose value it may take; a target with no source point that near
    * keeps its own value.
    * \param[in] distance ≥ 0; 0 = no limit. A few mean point spacings (the tool takes 3
    * of the source's spacing in u v w) keep parts the source lacks untouched. */
  void
  setMaxDistance (double distance)
  {
    max_distance_ = distance;
  }
  /** \brief The maximum distance in use (0 = no limit). */
  double
  getMaxDistance () const
  {
    return max_distance_;
  }

  /** \brief Average the k neighbours' values (true, for continuous values and colours)
    * or take their weighted vote (false, for categorical values). Without effect at k = 1.
    * \param[in] average true = inverse-distance weighted mean, false = weighted vote */
  void
  setAverage (bool average)
  {
    average_ = average;
  }
  /** \brief Whether the neighbours' values are averaged (true) or voted on (false). */
  bool
  getAverage () const
  {
    return average_;
  }

  /** \brief Worker threads of the lookup loop.
    * \param[in] threads number of threads, 0 = all cores */
  void
  setNumberOfThreads (unsigned int threads = 0)
  {
    threads_ = static_cast<int> (threads);
  }
  /** \brief The number of threads in use (0 = all cores). */
  unsigned int
  getNumberOfThreads () const
  {
    return static_cast<unsigned int> (threads_);
  }

  /** \brief Transfer the source instance's values to the other instances of its group.
    * \param[in] values N × c, row i the c channel values of labels row i
    * \param[out] output N × c: values, with the rows of the source group's other
    * instances replaced by the source's values at their correspondents (cleared on
    * failure)
    * \return false (PCL_ERROR) when there are no labels, values has not one row per
    * labels row or no column, the source label is 0, absent from the labels or in no
    * group, no source row has a finite u v w and values, or a parameter is out of range */
  bool
  transfer (const Eigen::MatrixXf& values, Eigen::MatrixXf& output);

  /** \brief What the last successful transfer did (counts of targets and source points). */
  const AttributeTransferResult&
  getResult () const
  {
    return result_;
  }

  /** \brief The class name, for messages. */
  const std::string&
  getClassName () const
  {
    return name_;
  }

private:
  /** \brief Check the inputs and parameters; PCL_ERROR and false when one is wrong. */
  bool
  initCompute (const Eigen::MatrixXf& values) const;

  LabelCloud::ConstPtr labels_;
  std::uint32_t source_label_;
  int neighbours_;
  double max_distance_;
  bool average_;
  int threads_;
  AttributeTransferResult result_;
  std::string name_;
};

} // namespace pcl_subsym
