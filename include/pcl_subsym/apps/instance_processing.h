/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * What the surface-processing applications (non-local denoising, shape completion) share:
 * the detection they are given (a labels cloud) and its check.
 */
#pragma once

#include <pcl_subsym/point_types.h>

#include <pcl/console/print.h>
#include <pcl/point_cloud.h>
#include <pcl/surface/processing.h>

#include <cstdint>
#include <map>
#include <string>
#include <utility>

namespace pcl_subsym
{

/** \brief A pcl::CloudSurfaceProcessing that works on the instances of a detection: the
  * labels cloud (labels.pcd's fields, one row per input point, u v w in the input's frame),
  * the reference label of each group, and the worker threads. Derived classes implement
  * performProcessing and call labelsMatchInput () first.
  * Holds shared pointers to its inputs; one process () at a time per object. */
template <typename PointT>
class InstanceProcessing : public pcl::CloudSurfaceProcessing<PointT, PointT>
{
public:
  using LabelCloud = pcl::PointCloud<PointInstanceLabel>;
  using pcl::CloudSurfaceProcessing<PointT, PointT>::input_;

  explicit InstanceProcessing (std::string name) : name_ (std::move (name)) {}

  /** \brief Class name, for messages. */
  const std::string&
  getClassName () const
  {
    return (name_);
  }

  /** \brief The detection: one row per input point, same order, u v w in the input's
    * frame. */
  void
  setLabels (const LabelCloud::ConstPtr& labels)
  {
    labels_ = labels;
  }
  const LabelCloud::ConstPtr&
  getLabels () const
  {
    return (labels_);
  }

  /** \brief The label of each group's reference instance (group id → label); groups not
    * listed find theirs from the labels (see groupInstances). */
  void
  setReferenceLabels (const std::map<int, std::uint32_t>& references)
  {
    references_ = references;
  }

  /** \brief Worker threads (0 = all cores). */
  void
  setNumberOfThreads (unsigned int threads)
  {
    threads_ = threads;
  }

protected:
  /** \brief True when the labels have one row per input point; otherwise PCL_ERROR. */
  bool
  labelsMatchInput () const
  {
    if (labels_ && labels_->size () == input_->size ())
      return (true);
    PCL_ERROR ("[pcl_subsym::%s::process] The labels (%zu) must have one row per input point (%zu).\n", name_.c_str (),
               labels_ ? labels_->size () : std::size_t (0), input_->size ());
    return (false);
  }

  std::string name_;
  LabelCloud::ConstPtr labels_;
  std::map<int, std::uint32_t> references_;
  unsigned int threads_ = 0;
};

} // namespace pcl_subsym
