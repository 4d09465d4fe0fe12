/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Consistent normal orientation for unorganized clouds, which the crease signs depend on
 * (a ridge seen with flipped normals is a valley): PCL orients normals toward a viewpoint
 * only, and a facade scanned from several stations, or a cloud whose viewpoint lies in
 * its own plane (NormalEstimationOMP's default origin under a wall at z = 0), gets signs
 * that flip from point to point.
 *
 *   orientNormalsConsistently   sign propagation along a minimum spanning tree of the kNN
 *                               graph (Hoppe et al. 1992), per connected part;
 *   normalSignDisagreement      how unoriented a cloud's normals look: the fraction of
 *                               near-parallel neighbour pairs whose signs disagree.
 *
 * Instantiated for pcl::PointNormal, pcl::PointXYZRGBNormal and pcl::PointXYZINormal;
 * other point types with normal fields: include <pcl_subsym/features/impl/normal_orientation.hpp>.
 *
 * Example:
 * \code
 *   pcl::NormalEstimationOMP<pcl::PointXYZRGBNormal, pcl::PointXYZRGBNormal> ne;
 *   ne.setInputCloud (cloud);
 *   ne.setKSearch (16);
 *   ne.compute (*cloud);
 *   if (pcl_subsym::normalSignDisagreement (*cloud) > 0.05)
 *     pcl_subsym::orientNormalsConsistently (*cloud, 16);
 * \endcode
 */
#pragma once

#include <pcl/point_cloud.h>
#include <pcl/search/search.h>

#include <cstddef>

namespace pcl_subsym
{

/** \brief Orient the normals of an unorganized cloud consistently.
  *
  * The sign is propagated over the k-nearest-neighbour graph along a minimum spanning tree
  * with weights 1 − |n_i·n_j| (Hoppe et al. 1992), so that it flips only across smooth
  * regions; each connected part then gets the sign under which most of its points have
  * their normal pointing away from the cloud's centroid (outward on closed shapes, toward
  * the open side on scans of one side). Points whose normal is not finite or not of unit
  * length (squared norm ≤ 0.5) take no part and are left as they are. Our own Prim over
  * the kd-tree's neighbour lists: PCL has no consistent orientation for unorganized
  * clouds.
  * \param[in,out] cloud points with normals
  * \param[in] k neighbours of the graph (16 is what the normals are usually fitted with)
  * \param[in] threads for the neighbour queries; 0 = all cores
  * \param[in] tree a search method already set on this cloud's points, or null (one is
  * built) */
template <typename PointT>
void
orientNormalsConsistently (pcl::PointCloud<PointT>& cloud, int k = 16, int threads = 0,
                           const typename pcl::search::Search<PointT>::Ptr& tree = nullptr);

/** \brief How unoriented the normals of a cloud look: over at most `samples` points
  * spread evenly over the cloud (deterministic) and their k nearest neighbours, the
  * fraction of the pairs with |n_i·n_j| ≥ 0.7 (near-parallel: smooth surface between
  * them) whose signs disagree. About 0 for consistently oriented normals, which flip only
  * across sharp creases (where |n_i·n_j| is small); about 0.5 for random signs.
  * \param[in] tree a search method already set on this cloud, or null (one is built)
  * \return the fraction, or 0 for a cloud with fewer than 2 valid normals */
template <typename PointT>
double
normalSignDisagreement (const pcl::PointCloud<PointT>& cloud, int k = 16, std::size_t samples = 2000,
                        const typename pcl::search::Search<PointT>::Ptr& tree = nullptr);

} // namespace pcl_subsym
