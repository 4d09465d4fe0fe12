/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The detection result as the applications (denoising, completion, attribute transfer)
 * see it: per group, its instances' points and each point's correspondent on the
 * group's reference instance (the label, group and u v w fields of labels.pcd).
 */
#pragma once

#include <pcl_subsym/point_types.h>

#include <pcl/point_cloud.h>
#include <pcl/types.h>

#include <cstdint>
#include <map>
#include <vector>

namespace pcl_subsym
{

/** \brief One instance of a group: its label and the indices of its points. */
struct LabelledInstance
{
  std::uint32_t label = 0;
  /** \brief Indices (ascending) into the labels cloud of the points with this label
    * and a finite u v w. */
  pcl::Indices indices;
};

/** \brief One group: its id, its instances by ascending label, and which of them is the
  * reference (the instance whose points are their own u v w). */
struct LabelledGroup
{
  int id = -1;
  std::vector<LabelledInstance> instances;
  /** \brief Position of the reference in instances, -1 when the group has none. */
  int reference = -1;
};

/** \brief Split a labels cloud (labels.pcd's fields, one row per point) into groups.
  *
  * Points with label 0, a negative group or a non-finite x y z / u v w are left out.
  * The reference of a group is the instance with the given label (references, by group
  * id) when given; otherwise the instance whose points lie closest to their own u v w
  * (median |p − uvw|): the reference's u v w are its own positions.
  * \param[in] labels one row per point, u v w in the same frame as x y z
  * \param[in] references optional: group id → label of its reference instance
  * \return the groups, by ascending id */
std::vector<LabelledGroup>
groupInstances (const pcl::PointCloud<PointInstanceLabel>& labels, const std::map<int, std::uint32_t>& references = {});

} // namespace pcl_subsym
