/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * PCL's k-d tree (pcl::KdTreeFLANN, and pcl::search::KdTree around it), compiled for
 * one query at a time.
 */
#pragma once

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <flann/algorithms/dist.h>

#include <memory>
#include <type_traits>

namespace pcl_subsym
{

/** \brief FLANN's squared Euclidean distance (flann::L2_Simple<float>) under a name of
  * our own.
  *
  * FLANN wraps every search, even of one query point, in `#pragma omp parallel
  * num_threads (params.cores)`; PCL's precompiled KdTreeFLANN is built with OpenMP, so
  * each single-point nearestKSearch or radiusSearch opens and closes an OpenMP team.
  * Measured on this project's 2-core machine, 100k random points, one nearest neighbour:
  * 2.7 µs per query through pcl::KdTreeFLANN, of which two futex calls and the team's
  * setup are about 2 µs; the same FLANN search compiled without OpenMP takes 0.4–0.6 µs.
  * The pipeline makes millions of single-point queries (curvature fits, smooth pieces,
  * region links, warps), all from its own threads, none batched.
  *
  * pcl::KdTreeFLANN takes its distance as a template argument. With this distinct type
  * the tree (PCL's code: the same index parameters, point representation, index mapping
  * and sorting, so the same results) and FLANN's index under it are instantiated in one
  * translation unit of this library that is compiled without OpenMP, and nowhere else;
  * being distinct types, they do not collide with the instantiations inside PCL's
  * libraries. */
struct SerialL2 : public flann::L2_Simple<float>
{};

/** \brief pcl::KdTreeFLANN without the per-query OpenMP team (see SerialL2). Instantiated
  * for the point types HasSerialKdTree lists. */
template <typename PointT>
using KdTree = pcl::KdTreeFLANN<PointT, SerialL2>;

/** \brief pcl::search::KdTree over KdTree, for PCL classes that take a search method
  * (features, MLS). Instantiated for the point types HasSerialKdTree lists. */
template <typename PointT>
using SearchKdTree = pcl::search::KdTree<PointT, KdTree<PointT>>;

/** \brief True for the point types KdTree and SearchKdTree are instantiated for; generic
  * code falls back to PCL's own tree for the others. */
template <typename PointT>
struct HasSerialKdTree : std::false_type
{};
template <>
struct HasSerialKdTree<pcl::PointXYZ> : std::true_type
{};
template <>
struct HasSerialKdTree<pcl::PointNormal> : std::true_type
{};
template <>
struct HasSerialKdTree<pcl::PointXYZRGBNormal> : std::true_type
{};
template <>
struct HasSerialKdTree<pcl::PointXYZINormal> : std::true_type
{};

/** \brief A k-d tree search for PointT: SearchKdTree where it is instantiated, else
  * pcl::search::KdTree. */
template <typename PointT>
typename pcl::search::Search<PointT>::Ptr
makeSearchKdTree (bool sorted = true)
{
  if constexpr (HasSerialKdTree<PointT>::value)
    return std::make_shared<SearchKdTree<PointT>> (sorted);
  else
    return std::make_shared<pcl::search::KdTree<PointT>> (sorted);
}

} // namespace pcl_subsym

#define PCL_SUBSYM_SERIAL_KDTREE(T)                                                                                    \
  extern template class pcl::KdTreeFLANN<T, pcl_subsym::SerialL2>;                                                     \
  extern template class pcl::search::KdTree<T, pcl_subsym::KdTree<T>>;
PCL_SUBSYM_SERIAL_KDTREE (pcl::PointXYZ)
PCL_SUBSYM_SERIAL_KDTREE (pcl::PointNormal)
PCL_SUBSYM_SERIAL_KDTREE (pcl::PointXYZRGBNormal)
PCL_SUBSYM_SERIAL_KDTREE (pcl::PointXYZINormal)
#undef PCL_SUBSYM_SERIAL_KDTREE
