/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The smooth map of a group's reference domain onto one of its instances, recovered
 * from the dense correspondences a detection leaves (labels.pcd: every instance point
 * and the reference point u v w it corresponds to). The applications move geometry
 * between the instances through it.
 */
#pragma once

#include <Eigen/Core>

#include <cstddef>
#include <vector>

namespace pcl_subsym
{

/** \brief Options of fitInstanceMap. */
struct InstanceMapOptions
{
  /** \brief Grid cells along the longest side of the fitted region (TpsWarper). Coarse
    * on purpose: the map between instances is low-frequency (a window a little wider, a
    * key a little taller), and each cell then averages the noise of many
    * correspondences, so the map does not follow the noise it is used to remove. */
  int grid_resolution = 8;
  /** \brief At most this many correspondences enter the fit (an even stride through
    * them; the fit averages per cell, so more only cost time). */
  std::size_t max_pairs = 6000;
  /** \brief λ_r of the warp's Hessian regulariser (TpsWarper's default). */
  double regularization = 1e-6;
  /** \brief Worker threads (0 = all cores). */
  int threads = 1;
};

/** \brief Fit the smooth map g: reference domain → instance to correspondences
  * g(from_j) ≈ to_j, and evaluate it and its Jacobian at query points.
  *
  * g is TpsWarper's thin-plate regularised displacement grid with the data term off
  * (λ_d = 0): one convex least-squares solve of the correspondences and the Hessian
  * regulariser, whose null space is the affine maps (an affine relation is reproduced
  * exactly). The Jacobian is the forward difference of g over 1e-3 of the fitted
  * region's diagonal (g is trilinear per cell, so the difference is exact inside a cell).
  * \param[in] from 3×n reference-domain points (u v w)
  * \param[in] to 3×n their correspondents on the instance (x y z)
  * \param[in] query 3×m points to map (reference domain)
  * \param[in] options grid, subsampling, regulariser
  * \param[out] mapped 3×m g(query)
  * \param[out] jacobians optional: m Jacobians dg/dx at the queries
  * \return false when the fit fails (fewer than 4 finite pairs, a degenerate grid) */
bool
fitInstanceMap (const Eigen::Matrix3Xf& from, const Eigen::Matrix3Xf& to, const Eigen::Matrix3Xf& query,
                const InstanceMapOptions& options, Eigen::Matrix3Xf& mapped,
                std::vector<Eigen::Matrix3f>* jacobians = nullptr);

} // namespace pcl_subsym
