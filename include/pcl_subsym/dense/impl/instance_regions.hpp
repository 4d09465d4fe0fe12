/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Implementation of InstanceRegionExtraction (see instance_regions.h). The template part
 * gathers positions and normals; the algorithm is the non-template
 * detail::extractInstanceRegions in src/dense/instance_regions.cpp. Include this file to
 * use the class with point types that file does not instantiate.
 */
#pragma once

#include <pcl_subsym/dense/instance_regions.h>

#include <pcl/common/point_tests.h>
#include <pcl/console/print.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

///////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointNT>
void
pcl_subsym::InstanceRegionExtraction<PointT, PointNT>::extract (std::vector<pcl::PointIndices>& regions)
{
  regions.clear ();
  frames_.clear ();
  if (!initCompute ())
    return;
  if (normals_ && normals_->size () != input_->size ()) {
    PCL_ERROR ("[pcl_subsym::%s::extract] The normals cloud has %zu points, the input %zu!\n", class_name_.c_str (),
               static_cast<std::size_t> (normals_->size ()), static_cast<std::size_t> (input_->size ()));
    deinitCompute ();
    return;
  }
  if (!(margin_ >= 0.0) || !std::isfinite (margin_) || !(depth_extension_fraction_ >= 0.0) ||
      !std::isfinite (depth_extension_fraction_) || !(min_axis_agreement_ >= 0.0) || min_axis_agreement_ > 1.0) {
    PCL_ERROR ("[pcl_subsym::%s::extract] Invalid margin %g, depth extension %g or axis agreement %g!\n",
               class_name_.c_str (), margin_, depth_extension_fraction_, min_axis_agreement_);
    deinitCompute ();
    return;
  }

  const std::size_t n = input_->size ();
  const float nan = std::numeric_limits<float>::quiet_NaN ();
  std::vector<Eigen::Vector3f> positions (n, Eigen::Vector3f::Constant (nan));
  std::vector<Eigen::Vector3f> normals;
  if (normals_)
    normals.assign (n, Eigen::Vector3f::Constant (nan));
  std::vector<int> candidates;
  candidates.reserve (indices_->size ());
  for (const auto idx : *indices_) {
    const PointT& p = (*input_)[idx];
    if (!pcl::isFinite (p))
      continue;
    positions[idx] = p.getVector3fMap ();
    if (normals_) {
      const PointNT& q = (*normals_)[idx];
      normals[idx] = Eigen::Vector3f (q.normal_x, q.normal_y, q.normal_z);
    }
    candidates.push_back (static_cast<int> (idx));
  }
  std::sort (candidates.begin (), candidates.end ());
  candidates.erase (std::unique (candidates.begin (), candidates.end ()), candidates.end ());

  detail::InstanceRegionParameters params;
  params.margin = static_cast<float> (margin_);
  params.depth_extension_fraction = static_cast<float> (depth_extension_fraction_);
  params.min_axis_agreement = static_cast<float> (min_axis_agreement_);
  params.threads = static_cast<int> (threads_);
  detail::extractInstanceRegions (positions, normals, candidates, outlines_, params, regions, frames_);
  for (auto& r : regions)
    r.header = input_->header;
  deinitCompute ();
}
