/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Template part of feature_graph.h: buildCreaseSkeleton for crease lines that come from
 * elsewhere. Include this file for point types that src/features/feature_graph.cpp does
 * not instantiate.
 */
#pragma once

#include <pcl_subsym/features/feature_graph.h>
#include <pcl_subsym/point_types.h>

#include <pcl/PointIndices.h>
#include <pcl/common/point_tests.h> // for pcl::isFinite
#include <pcl/point_cloud.h>

#include <vector>

namespace pcl_subsym
{
namespace detail
{

/** \brief For every point, the points of the same group within radius (uniform grid).
  * \param[in] positions point positions
  * \param[in] groups group id per point; points of different groups are never linked */
void
groupRadiusAdjacency (const std::vector<Eigen::Vector3f>& positions, const std::vector<int>& groups, float radius,
                      std::vector<std::vector<int>>& neighbours);

} // namespace detail
} // namespace pcl_subsym

///////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT>
bool
pcl_subsym::buildCreaseSkeleton (const pcl::PointCloud<PointT>& cloud,
                                 const pcl::PointCloud<SignedCurvature>& curvature,
                                 const std::vector<pcl::PointIndices>& lines, const std::vector<int>& kinds,
                                 float radius, CreaseSkeleton& skeleton)
{
  skeleton.clear ();
  if (curvature.size () != cloud.size () || kinds.size () != lines.size () || !(radius > 0.0f))
    return (false);
  for (std::size_t l = 0; l < lines.size (); ++l)
    for (const auto idx : lines[l].indices) {
      if (idx < 0 || static_cast<std::size_t> (idx) >= cloud.size ()) {
        skeleton.clear ();
        return (false);
      }
      if (!pcl::isFinite (cloud[idx]))
        continue;
      skeleton.indices.push_back (static_cast<int> (idx));
      skeleton.positions.push_back (cloud[idx].getVector3fMap ());
      skeleton.kinds.push_back (kinds[l] >= 0 ? 1 : -1);
      skeleton.kmax.push_back (curvature[idx].kmax);
      skeleton.components.push_back (static_cast<int> (l));
    }
  skeleton.radius = radius;
  detail::groupRadiusAdjacency (skeleton.positions, skeleton.components, radius, skeleton.neighbours);
  return (true);
}
