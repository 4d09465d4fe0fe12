/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Implementation of SignedCurvatureEstimation (see signed_curvature.h). Include this
 * file to use the estimator with point types that src/features/signed_curvature.cpp
 * does not instantiate.
 */
#pragma once

#include <pcl_subsym/features/signed_curvature.h>
#include <pcl_subsym/threads.h>

#include <pcl/common/point_tests.h> // for pcl::isFinite

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace pcl_subsym
{
namespace detail
{

/** Reciprocal 1-norm condition number of the equilibrated normal equations below which a
  * neighbourhood counts as degenerate (all neighbours on a line, on two parallel scan
  * lines, ...). Measured: healthy neighbourhoods, boundary corners included, >= 4e-3;
  * exactly degenerate ones <= 1e-14. */
constexpr double kSignedCurvatureMinRcond = 1e-6;

/** Writes NaN into the five curvature fields of an output point. */
template <typename PointOutT>
inline void
setSignedCurvatureNaN (PointOutT& out)
{
  const float nan = std::numeric_limits<float>::quiet_NaN ();
  out.kmax = out.kmin = nan;
  out.dx = out.dy = out.dz = nan;
}

/** Inverse of a symmetric positive definite 6×6 matrix by an unrolled Cholesky
  * factorisation A = L Lᵀ, A⁻¹ = L⁻ᵀ L⁻¹ (Eigen's generic solve path is several times
  * slower at this size). Reads the lower triangle. \return false if a pivot is not > 0. */
inline bool
invertSpd6 (const Eigen::Matrix<double, 6, 6>& A, Eigen::Matrix<double, 6, 6>& A_inv)
{
  double L[6][6] = {};
  double inv_diag[6];
  for (int j = 0; j < 6; ++j) {
    double s = A (j, j);
    for (int k = 0; k < j; ++k)
      s -= L[j][k] * L[j][k];
    if (!(s > 0.0))
      return (false);
    L[j][j] = std::sqrt (s);
    inv_diag[j] = 1.0 / L[j][j];
    for (int i = j + 1; i < 6; ++i) {
      double t = A (i, j);
      for (int k = 0; k < j; ++k)
        t -= L[i][k] * L[j][k];
      L[i][j] = t * inv_diag[j];
    }
  }
  // M = L⁻¹ (lower triangular), column by column.
  double M[6][6] = {};
  for (int j = 0; j < 6; ++j) {
    M[j][j] = inv_diag[j];
    for (int i = j + 1; i < 6; ++i) {
      double t = 0.0;
      for (int k = j; k < i; ++k)
        t -= L[i][k] * M[k][j];
      M[i][j] = t * inv_diag[i];
    }
  }
  // A⁻¹ = Mᵀ M.
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j <= i; ++j) {
      double t = 0.0;
      for (int k = i; k < 6; ++k)
        t += M[k][i] * M[k][j];
      A_inv (i, j) = A_inv (j, i) = t;
    }
  return (true);
}

} // namespace detail

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointInT, typename PointNT, typename PointOutT>
void
SignedCurvatureEstimation<PointInT, PointNT, PointOutT>::setNumberOfThreads (unsigned int nr_threads)
{
  threads_ = threadCount (nr_threads);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointInT, typename PointNT, typename PointOutT>
bool
SignedCurvatureEstimation<PointInT, PointNT, PointOutT>::initCompute ()
{
  if (!(gaussian_scale_ > 0.0f) || !std::isfinite (gaussian_scale_)) {
    PCL_ERROR ("[pcl_subsym::%s::compute] Gaussian scale must be positive and finite (is %g).\n",
               getClassName ().c_str (), static_cast<double> (gaussian_scale_));
    return (false);
  }
  if (min_neighbors_ < 6) {
    PCL_ERROR ("[pcl_subsym::%s::compute] Minimum number of neighbours must be at least 6 (is %d).\n",
               getClassName ().c_str (), min_neighbors_);
    return (false);
  }
  return (pcl::FeatureFromNormals<PointInT, PointNT, PointOutT>::initCompute ());
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointInT, typename PointNT, typename PointOutT>
bool
SignedCurvatureEstimation<PointInT, PointNT, PointOutT>::fitQuadric (const PointCloudIn& surface,
                                                                     const Eigen::Vector3d& p, const Eigen::Vector3d& u,
                                                                     const Eigen::Vector3d& v, const Eigen::Vector3d& n,
                                                                     const pcl::Indices& indices, double inv_r,
                                                                     double inv_sigma2,
                                                                     Eigen::Matrix<double, 6, 1>& coeffs) const
{
  // Weighted moments of the monomials (X², XY, Y², X, Y, 1) in coordinates scaled by 1/R:
  // the 6×6 normal matrix has only 15 distinct entries, the moments X^i Y^j, i + j <= 4.
  double s00 = 0, s10 = 0, s01 = 0, s20 = 0, s11 = 0, s02 = 0, s30 = 0, s21 = 0, s12 = 0, s03 = 0, s40 = 0, s31 = 0,
         s22 = 0, s13 = 0, s04 = 0;
  // Right-hand side: weighted H · monomial.
  double t20 = 0, t11 = 0, t02 = 0, t10 = 0, t01 = 0, t00 = 0;
  int count = 0;
  for (const auto& q_idx : indices) {
    const PointInT& q = surface[q_idx];
    if (!pcl::isFinite (q))
      continue;
    const Eigen::Vector3d dq = (q.getVector3fMap ().template cast<double> () - p) * inv_r;
    const double x = dq.dot (u);
    const double y = dq.dot (v);
    const double h = dq.dot (n);
    // Single-precision exp: the weights need no more, and it is twice as fast.
    const double w = static_cast<double> (std::exp (static_cast<float> (-dq.squaredNorm () * inv_sigma2)));
    ++count;
    const double wx = w * x, wy = w * y;
    const double wxx = wx * x, wxy = wx * y, wyy = wy * y;
    s00 += w;
    s10 += wx;
    s01 += wy;
    s20 += wxx;
    s11 += wxy;
    s02 += wyy;
    s30 += wxx * x;
    s21 += wxx * y;
    s12 += wxy * y;
    s03 += wyy * y;
    s40 += wxx * x * x;
    s31 += wxx * x * y;
    s22 += wxx * y * y;
    s13 += wxy * y * y;
    s04 += wyy * y * y;
    t20 += wxx * h;
    t11 += wxy * h;
    t02 += wyy * h;
    t10 += wx * h;
    t01 += wy * h;
    t00 += w * h;
  }
  if (count < min_neighbors_ || !(s00 > 0.0))
    return (false);

  // Rows/columns in the order (a b c d e f) of h = a X² + b XY + c Y² + d X + e Y + f.
  Eigen::Matrix<double, 6, 6> A;
  // clang-format off
  A << s40, s31, s22, s30, s21, s20,
       s31, s22, s13, s21, s12, s11,
       s22, s13, s04, s12, s03, s02,
       s30, s21, s12, s20, s11, s10,
       s21, s12, s03, s11, s02, s01,
       s20, s11, s02, s10, s01, s00;
  // clang-format on
  Eigen::Matrix<double, 6, 1> b;
  b << t20, t11, t02, t10, t01, t00;

  // Jacobi equilibration: unit diagonal, so the condition estimate measures geometry.
  Eigen::Matrix<double, 6, 1> dscale;
  for (int i = 0; i < 6; ++i) {
    if (!(A (i, i) > 0.0))
      return (false);
    dscale[i] = 1.0 / std::sqrt (A (i, i));
  }
  A = dscale.asDiagonal () * A * dscale.asDiagonal ();
  b = dscale.asDiagonal () * b;

  // Cholesky and the explicit inverse: for a 6×6 this is cheaper than an iterative
  // condition estimate, and gives the exact 1-norm reciprocal condition number.
  Eigen::Matrix<double, 6, 6> A_inv;
  if (!detail::invertSpd6 (A, A_inv))
    return (false);
  const double rcond =
      1.0 / (A.cwiseAbs ().colwise ().sum ().maxCoeff () * A_inv.cwiseAbs ().colwise ().sum ().maxCoeff ());
  if (!(rcond >= detail::kSignedCurvatureMinRcond))
    return (false);
  coeffs = dscale.asDiagonal () * (A_inv * b);
  return (coeffs.allFinite ());
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointInT, typename PointNT, typename PointOutT>
bool
SignedCurvatureEstimation<PointInT, PointNT, PointOutT>::computePointSignedCurvature (
    const PointCloudIn& surface, const Eigen::Vector3f& point, const Eigen::Vector3f& normal,
    const pcl::Indices& indices, float radius, float& kmax, float& kmin, Eigen::Vector3f& direction) const
{
  const float nan = std::numeric_limits<float>::quiet_NaN ();
  kmax = kmin = nan;
  direction.setConstant (nan);

  if (!point.allFinite () || !normal.allFinite () || !std::isfinite (radius) || !(radius > 0.0f) ||
      static_cast<int> (indices.size ()) < min_neighbors_)
    return (false);
  const double n_norm = normal.template cast<double> ().norm ();
  if (!(n_norm > 0.0))
    return (false);

  const Eigen::Vector3d p = point.template cast<double> ();
  const Eigen::Vector3d n_in = normal.template cast<double> () / n_norm;
  const double inv_r = 1.0 / static_cast<double> (radius);
  const double sigma = static_cast<double> (gaussian_scale_);
  const double inv_sigma2 = 1.0 / (sigma * sigma); // in coordinates scaled by 1/R

  Eigen::Vector3d n = n_in;
  Eigen::Vector3d u = n.unitOrthogonal ();
  Eigen::Vector3d v = n.cross (u);
  Eigen::Matrix<double, 6, 1> c;
  if (!fitQuadric (surface, p, u, v, n, indices, inv_r, inv_sigma2, c))
    return (false);

  if (refine_normal_) {
    // Normal of the fitted surface at (0, 0): (-d, -e, 1) in the frame (u, v, n); it lies
    // on the side of the input normal, so the sign convention is kept.
    const Eigen::Vector3d n_fit = (n - c[3] * u - c[4] * v).normalized ();
    if (n_fit.allFinite ()) {
      n = n_fit;
      u = n.unitOrthogonal ();
      v = n.cross (u);
      if (!fitQuadric (surface, p, u, v, n, indices, inv_r, inv_sigma2, c))
        return (false);
    }
  }

  // Fundamental forms of X(x, y) = (x, y, h(x, y)) at (0, 0), in scaled coordinates.
  const double ca = c[0], cb = c[1], cc = c[2], cd = c[3], ce = c[4];
  const double inv_w = 1.0 / std::sqrt (1.0 + cd * cd + ce * ce);
  const double L = 2.0 * ca * inv_w, M = cb * inv_w, N = 2.0 * cc * inv_w;
  // I = [1+d², de; de, 1+e²] = Lc Lcᵀ (Cholesky).
  const double l11 = std::sqrt (1.0 + cd * cd);
  const double l21 = cd * ce / l11;
  const double l22 = std::sqrt (1.0 + ce * ce - l21 * l21);
  // C = Lc⁻¹ II Lc⁻ᵀ, symmetric with the eigenvalues of S = I⁻¹ II.
  // Lc⁻¹ = [1/l11, 0; -l21/(l11 l22), 1/l22].
  const double i11 = 1.0 / l11, i21 = -l21 / (l11 * l22), i22 = 1.0 / l22;
  // T = Lc⁻¹ II
  const double t11 = i11 * L, t12 = i11 * M;
  const double t21 = i21 * L + i22 * M, t22 = i21 * M + i22 * N;
  // C = T Lc⁻ᵀ
  const double c11 = t11 * i11;
  const double c12 = t11 * i21 + t12 * i22;
  const double c22 = t21 * i21 + t22 * i22;
  // Closed-form symmetric 2×2 eigen-decomposition.
  const double mean = 0.5 * (c11 + c22);
  const double half_diff = 0.5 * (c11 - c22);
  const double rad = std::sqrt (half_diff * half_diff + c12 * c12);
  const double lambda1 = mean + rad, lambda2 = mean - rad;
  const double theta = 0.5 * std::atan2 (c12, half_diff);
  double z1 = std::cos (theta), z2 = std::sin (theta); // eigenvector of lambda1
  // Signed curvature with the normal: bending away from n is positive.
  double k1 = -lambda1, k2 = -lambda2;
  if (std::abs (k2) > std::abs (k1)) {
    std::swap (k1, k2);
    const double tmp = z1;
    z1 = -z2; // eigenvector of lambda2, orthogonal to that of lambda1
    z2 = tmp;
  }
  // Parameter-space direction y = Lc⁻ᵀ z, 3D tangent y₀ X_x + y₁ X_y with
  // X_x = u + d n, X_y = v + e n, then projected orthogonal to the input normal.
  const double y1 = i11 * z1 + i21 * z2;
  const double y2 = i22 * z2;
  Eigen::Vector3d t = y1 * (u + cd * n) + y2 * (v + ce * n);
  t -= t.dot (n_in) * n_in;
  const double t_norm = t.norm ();
  if (!(t_norm > 0.0) || !std::isfinite (k1) || !std::isfinite (k2))
    return (false);

  kmax = static_cast<float> (k1 * inv_r);
  kmin = static_cast<float> (k2 * inv_r);
  direction = (t / t_norm).template cast<float> ();
  return (std::isfinite (kmax) && std::isfinite (kmin));
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointInT, typename PointNT, typename PointOutT>
void
SignedCurvatureEstimation<PointInT, PointNT, PointOutT>::computeFeature (PointCloudOut& output)
{
  // Per-thread scratch: copied once per thread, then reused (no allocation per point once
  // the vectors have grown to the largest neighbourhood).
  pcl::Indices nn_indices (k_);
  std::vector<float> nn_dists (k_);

  const bool same_surface = (surface_ == input_);
  const bool use_k = (k_ > 0);
  const float fixed_radius = static_cast<float> (search_radius_);
  const PointCloudIn& surface = *surface_;
  const PointCloudIn& input = *input_;
  const PointCloudN& normals = *normals_;
  const pcl::Indices& indices = *indices_;
  const std::ptrdiff_t nr_points = static_cast<std::ptrdiff_t> (indices.size ());
  bool dense = true;

#pragma omp parallel for \
  default(none) \
  shared(output, surface, input, normals, indices, same_surface, use_k, fixed_radius, nr_points) \
  firstprivate(nn_indices, nn_dists) \
  reduction(&& : dense) \
  schedule(dynamic, 256) \
  num_threads(threads_)
  for (std::ptrdiff_t idx = 0; idx < nr_points; ++idx) {
    PointOutT& out = output[idx];
    const PointInT& p = input[indices[idx]];
    if (!pcl::isFinite (p) || this->searchForNeighbors (indices[idx], search_parameter_, nn_indices, nn_dists) == 0) {
      detail::setSignedCurvatureNaN (out);
      dense = false;
      continue;
    }
    const Eigen::Vector3f pos = p.getVector3fMap ();

    // The normal at p: its own, or its nearest surface neighbour's.
    std::size_t n_idx = static_cast<std::size_t> (indices[idx]);
    if (!same_surface) {
      std::size_t best = 0;
      float best_d2 = std::numeric_limits<float>::max ();
      for (std::size_t j = 0; j < nn_indices.size (); ++j) {
        const float d2 = (surface[nn_indices[j]].getVector3fMap () - pos).squaredNorm ();
        if (d2 < best_d2) {
          best_d2 = d2;
          best = j;
        }
      }
      n_idx = static_cast<std::size_t> (nn_indices[best]);
    }
    const PointNT& pn = normals[n_idx];
    const Eigen::Vector3f normal (pn.normal_x, pn.normal_y, pn.normal_z);

    // Kernel radius: the search radius, or the farthest of the k neighbours.
    float radius = fixed_radius;
    if (use_k) {
      float max_d2 = 0.0f;
      for (const auto& j : nn_indices) {
        const PointInT& q = surface[j];
        if (pcl::isFinite (q))
          max_d2 = std::max (max_d2, (q.getVector3fMap () - pos).squaredNorm ());
      }
      radius = std::sqrt (max_d2);
    }

    Eigen::Vector3f direction;
    if (!computePointSignedCurvature (surface, pos, normal, nn_indices, radius, out.kmax, out.kmin, direction)) {
      detail::setSignedCurvatureNaN (out);
      dense = false;
      continue;
    }
    out.dx = direction[0];
    out.dy = direction[1];
    out.dz = direction[2];
  }
  output.is_dense = dense;
}

} // namespace pcl_subsym

#define PCL_SUBSYM_INSTANTIATE_SignedCurvatureEstimation(T, NT, OutT)                                                  \
  template class pcl_subsym::SignedCurvatureEstimation<T, NT, OutT>;
