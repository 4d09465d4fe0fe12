/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Signed principal curvatures by a moving-least-squares quadric height-field fit
 * (stage 2 of the pipeline, Berner et al. 2011 §4.1).
 */
#pragma once

#include <pcl_subsym/point_types.h>

#include <pcl/features/feature.h>

namespace pcl_subsym
{

/** \brief SignedCurvatureEstimation estimates, at every point of a cloud with normals, the
  * two principal curvatures signed with respect to the normal and the principal direction
  * of the one of largest magnitude, by a weighted least-squares quadric fit [DB02].
  *
  * The recommended PointOutT is pcl_subsym::SignedCurvature (any type with the float
  * fields kmax, kmin, dx, dy, dz works).
  *
  * Per query point p with unit normal n (taken from the normals cloud, see below):
  *  - tangent frame (u, v, n), neighbours q from the search surface by the Feature
  *    base's setRadiusSearch / setKSearch, local coordinates
  *    (x, y, h) = ((q-p)·u, (q-p)·v, (q-p)·n);
  *  - kernel radius R = the search radius (radius search) or the distance to the
  *    farthest neighbour (k search); Gaussian weights w = exp(-|q-p|² / σ²) with
  *    σ = gaussian_scale_ · R (default 0.5, i.e. σ = R/2, w(R) = e^-4);
  *  - weighted least squares fit of the full quadric
  *    h(x, y) = a x² + b xy + c y² + d x + e y + f; the linear and constant terms keep a
  *    tilted normal or noise on p from biasing the second-order terms. Solved as a
  *    fixed-size 6×6 normal-equation system in double precision, in coordinates scaled
  *    by 1/R and Jacobi-equilibrated (so the result does not depend on the units);
  *  - shape operator of the fitted surface at (0, 0) with its gradient:
  *    I = [1+d², de; de, 1+e²], II = [2a, b; b, 2c] / √(1+d²+e²), S = I⁻¹ II, solved as
  *    the symmetric problem L⁻¹ II L⁻ᵀ with I = L Lᵀ;
  *  - sign: curvature = −(eigenvalue of S), so a surface bending away from its normal is
  *    positive: a sphere with outward normals has kmax = kmin = +1/r, ridges are
  *    positive, valleys negative;
  *  - kmax is the curvature of largest magnitude, kmin the other; (dx, dy, dz) is the
  *    eigenvector of kmax mapped to 3D (y₀ ∂x + y₁ ∂y of the fitted surface), projected
  *    onto the plane orthogonal to the input normal n and normalised.
  *
  * Optionally (setRefineNormal) the fit is repeated once in the frame of the fitted
  * surface's normal, which helps when the input normals are poor; the sign stays
  * relative to the input normal's side.
  *
  * Invalid estimates are NaN (all five fields) and make the output's is_dense false: a
  * non-finite query point or normal, fewer than getMinNumberOfNeighbors () finite
  * neighbours (at least 6, the number of unknowns), a degenerate neighbourhood (e.g.
  * all neighbours on a line or on two parallel scan lines: reciprocal 1-norm condition
  * number of the equilibrated normal equations below 1e-6).
  *
  * Normals: when the search surface is the input cloud (the default), the normal of an
  * input point is normals[index]. With a different search surface the normals belong to
  * the surface (as in every pcl::FeatureFromNormals), and the normal of a query point
  * is that of its nearest surface neighbour.
  *
  * Holds non-owning shared references to the input, surface, normals and search
  * method; compute() is parallelised with OpenMP and its result does not depend on the
  * number of threads; one instance must not run compute() from two threads at once.
  *
  * \note Berner et al. 2011, §4.1 ("principal curvature values and directions at every
  * point of the model using moving-least-squares fitting [DB02]").
  * \ingroup features
  *
  * \code
  * pcl_subsym::SignedCurvatureEstimation<pcl::PointNormal, pcl::PointNormal> curvature;
  * curvature.setInputCloud (cloud);   // pcl::PointCloud<pcl::PointNormal>::Ptr
  * curvature.setInputNormals (cloud); // consistently oriented (orientNormalsConsistently)
  * curvature.setRadiusSearch (3.1 * spacing);
  * pcl::PointCloud<pcl_subsym::SignedCurvature> k;
  * curvature.compute (k); // k[i].kmax, k[i].kmin, kmax's direction; NaN where the fit failed
  * \endcode
  */
template <typename PointInT, typename PointNT, typename PointOutT = pcl_subsym::SignedCurvature>
class SignedCurvatureEstimation : public pcl::FeatureFromNormals<PointInT, PointNT, PointOutT>
{
public:
  using Ptr = std::shared_ptr<SignedCurvatureEstimation<PointInT, PointNT, PointOutT>>;
  using ConstPtr = std::shared_ptr<const SignedCurvatureEstimation<PointInT, PointNT, PointOutT>>;
  using pcl::Feature<PointInT, PointOutT>::feature_name_;
  using pcl::Feature<PointInT, PointOutT>::getClassName;
  using pcl::Feature<PointInT, PointOutT>::indices_;
  using pcl::Feature<PointInT, PointOutT>::k_;
  using pcl::Feature<PointInT, PointOutT>::search_radius_;
  using pcl::Feature<PointInT, PointOutT>::search_parameter_;
  using pcl::Feature<PointInT, PointOutT>::surface_;
  using pcl::Feature<PointInT, PointOutT>::input_;
  using pcl::FeatureFromNormals<PointInT, PointNT, PointOutT>::normals_;

  using PointCloudOut = typename pcl::Feature<PointInT, PointOutT>::PointCloudOut;
  using PointCloudIn = pcl::PointCloud<PointInT>;
  using PointCloudN = pcl::PointCloud<PointNT>;

  /** \brief Constructor.
    * \param[in] nr_threads the number of threads compute() uses (0 = all cores)
    */
  explicit SignedCurvatureEstimation (unsigned int nr_threads = 0)
    : gaussian_scale_ (0.5f), refine_normal_ (false), min_neighbors_ (6), threads_ (1)
  {
    feature_name_ = "SignedCurvatureEstimation";
    setNumberOfThreads (nr_threads);
  }

  /** \brief Set the number of threads compute() uses.
    * \param[in] nr_threads the number of threads (0 = all cores, the default)
    */
  void
  setNumberOfThreads (unsigned int nr_threads = 0);

  /** \brief \return the number of threads compute() uses.
    */
  unsigned int
  getNumberOfThreads () const
  {
    return (threads_);
  }

  /** \brief Set the width of the Gaussian weights of the MLS fit, relative to the kernel
    * radius R: w = exp(-d² / σ²) with σ = scale · R (R = search radius, or the distance
    * to the farthest neighbour for a k search).
    * \param[in] scale σ / R, > 0 (default 0.5)
    * \note Berner et al. 2011, §4.1 (moving-least-squares weights of [DB02])
    */
  void
  setGaussianScale (float scale)
  {
    gaussian_scale_ = scale;
  }

  /** \brief \return σ / R, the relative width of the Gaussian weights.
    */
  float
  getGaussianScale () const
  {
    return (gaussian_scale_);
  }

  /** \brief Refit once in the tangent frame of the first fit's surface normal (twice the
    * cost; helps with poor input normals). Off by default.
    * \param[in] refine true to refine
    */
  void
  setRefineNormal (bool refine)
  {
    refine_normal_ = refine;
  }

  /** \brief \return whether the fit is repeated in the fitted normal's frame.
    */
  bool
  getRefineNormal () const
  {
    return (refine_normal_);
  }

  /** \brief Set the minimum number of finite neighbours (the query point included when
    * it is in the search surface) below which the estimate is NaN.
    * \param[in] min_neighbors at least 6, the number of quadric coefficients (default 6)
    */
  void
  setMinNumberOfNeighbors (int min_neighbors)
  {
    min_neighbors_ = min_neighbors;
  }

  /** \brief \return the minimum number of finite neighbours of a valid estimate.
    */
  int
  getMinNumberOfNeighbors () const
  {
    return (min_neighbors_);
  }

  /** \brief Estimate the signed principal curvatures at one point from given neighbours.
    * Const and thread-safe; allocates nothing.
    * \param[in] surface the cloud the neighbour indices refer to
    * \param[in] point the query position p
    * \param[in] normal the normal n at p (need not be unit length); the signs refer to it
    * \param[in] indices the neighbours of p in surface (non-finite ones are skipped)
    * \param[in] radius the kernel radius R (> 0); σ = getGaussianScale () · R
    * \param[out] kmax the signed curvature of largest magnitude
    * \param[out] kmin the other signed principal curvature
    * \param[out] direction the unit principal direction of kmax, orthogonal to n
    * \return false (outputs NaN) if the neighbourhood is too small or degenerate or an
    * input is not finite
    */
  bool
  computePointSignedCurvature (const PointCloudIn& surface, const Eigen::Vector3f& point, const Eigen::Vector3f& normal,
                               const pcl::Indices& indices, float radius, float& kmax, float& kmin,
                               Eigen::Vector3f& direction) const;

protected:
  /** \brief Validate the parameters, then the Feature base's checks.
    * \return true if compute() can proceed
    */
  bool
  initCompute () override;

  /** \brief Estimate the signed curvatures for all points given in <setInputCloud (),
    * setIndices ()> using the surface in setSearchSurface () and the spatial locator in
    * setSearchMethod ().
    * \param[out] output one estimate per index
    */
  void
  computeFeature (PointCloudOut& output) override;

private:
  /** \brief One weighted quadric fit in the frame (u, v, n) around p.
    * \return false if degenerate; else the coefficients (a b c d e f) in coordinates
    * scaled by 1/R in coeffs. */
  bool
  fitQuadric (const PointCloudIn& surface, const Eigen::Vector3d& p, const Eigen::Vector3d& u, const Eigen::Vector3d& v,
              const Eigen::Vector3d& n, const pcl::Indices& indices, double inv_r, double inv_sigma2,
              Eigen::Matrix<double, 6, 1>& coeffs) const;

  /** \brief σ / R, the relative width of the Gaussian weights. */
  float gaussian_scale_;
  /** \brief Repeat the fit in the fitted normal's frame. */
  bool refine_normal_;
  /** \brief Minimum number of finite neighbours of a valid estimate (≥ 6). */
  int min_neighbors_;
  /** \brief Number of OpenMP threads. */
  unsigned int threads_;
};

} // namespace pcl_subsym

#ifdef PCL_NO_PRECOMPILE
#include <pcl_subsym/features/impl/signed_curvature.hpp>
#endif
