/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Implementation of SubspaceRegistration (see subspace_registration.h). Include this
 * file to use the registration with point types that
 * src/subspace/subspace_registration.cpp does not instantiate.
 */
#pragma once

#include <pcl_subsym/subspace/subspace_registration.h>

#include <pcl/console/print.h>
#include <pcl/type_traits.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace pcl_subsym
{
namespace detail
{

/** Relative eigenvalue below which a direction of an equilibrated normal-equation
  * system counts as unconstrained (left unchanged). */
constexpr double kSubspaceRegistrationRcond = 1e-10;
/** Automatic convergence thresholds, relative to the model size / in radians. */
constexpr double kSubspaceRegistrationRelativeEpsilon = 1e-6;

/** Solves the symmetric positive semi-definite system a x = b by a Jacobi-equilibrated
  * pseudo-inverse (unconstrained directions get 0). */
inline Eigen::VectorXd
solveSemiDefinite (const Eigen::MatrixXd& a, const Eigen::VectorXd& b)
{
  const Eigen::Index m = a.rows ();
  Eigen::VectorXd s (m);
  for (Eigen::Index i = 0; i < m; ++i)
    s[i] = (a (i, i) > 0.0) ? 1.0 / std::sqrt (a (i, i)) : 1.0;
  const Eigen::MatrixXd as = s.asDiagonal () * a * s.asDiagonal ();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es (as);
  const double largest = es.eigenvalues ().cwiseAbs ().maxCoeff ();
  Eigen::VectorXd y = es.eigenvectors ().transpose () * (s.asDiagonal () * b);
  for (Eigen::Index i = 0; i < m; ++i) {
    const double ev = es.eigenvalues ()[i];
    y[i] = (ev > kSubspaceRegistrationRcond * largest && ev > 0.0) ? y[i] / ev : 0.0;
  }
  return (s.asDiagonal () * (es.eigenvectors () * y));
}

/** The nearest rotation to a 3×3 matrix (polar factor, det +1). */
inline Eigen::Matrix3d
nearestRotation (const Eigen::Matrix3d& m)
{
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd (m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d u = svd.matrixU ();
  if ((u * svd.matrixV ().transpose ()).determinant () < 0.0)
    u.col (2) = -u.col (2);
  return (u * svd.matrixV ().transpose ());
}

/** One residual row a·(p − q) of a correspondence (a = the target normal for
  * point-to-plane, a coordinate axis for point-to-point). */
struct SubspaceRow
{
  std::size_t slot;  // position in the indices (the model point indices_[slot])
  Eigen::Vector3d a; // row direction, target frame
  Eigen::Vector3d q; // target point
};

} // namespace detail

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
SubspaceRegistration<PointSource, PointTarget>::SubspaceRegistration ()
  : use_point_to_plane_ (true)
  , coefficient_epsilon_ (0.0)
  , regularization_ (0.0)
  , solver_ (Solver::Alternating)
  , damping_ (0.01)
  , inner_iterations_ (5)
  , owns_source_ (false)
  , fitted_points_ (3, 0)
{
  reg_name_ = "SubspaceRegistration";
  max_iterations_ = 100;
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
void
SubspaceRegistration<PointSource, PointTarget>::setModel (const SubspaceModel::ConstPtr& model)
{
  model_ = model;
  if (!model_ || model_->empty ())
    return;
  if (input_ && !owns_source_)
    return; // the user's source cloud (its size is checked in align)
  PointCloudSourcePtr source (new PointCloudSource);
  const Eigen::Matrix3Xd& mean = model_->getMean ();
  source->resize (static_cast<std::size_t> (mean.cols ()));
  for (Eigen::Index j = 0; j < mean.cols (); ++j) {
    PointSource& p = (*source)[static_cast<std::size_t> (j)];
    p.x = static_cast<float> (mean (0, j));
    p.y = static_cast<float> (mean (1, j));
    p.z = static_cast<float> (mean (2, j));
  }
  source->width = static_cast<std::uint32_t> (source->size ());
  source->height = 1;
  source->is_dense = true;
  Base::setInputSource (source);
  owns_source_ = true;
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
void
SubspaceRegistration<PointSource, PointTarget>::setInputSource (const PointCloudSourceConstPtr& cloud)
{
  Base::setInputSource (cloud);
  owns_source_ = false;
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
void
SubspaceRegistration<PointSource, PointTarget>::fail (PointCloudSource& output)
{
  output.clear ();
  converged_ = false;
  nr_iterations_ = 0;
  result_ = SubspaceFitResult ();
  fitted_points_.resize (3, 0);
  correspondences_->clear ();
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
bool
SubspaceRegistration<PointSource, PointTarget>::initCompute ()
{
  if (!model_ || model_->empty ()) {
    PCL_ERROR ("[pcl_subsym::%s::compute] No subspace model was given (setModel).\n", getClassName ().c_str ());
    return (false);
  }
  if (!input_) {
    PCL_ERROR ("[pcl_subsym::%s::compute] No source cloud (setModel installs one).\n", getClassName ().c_str ());
    return (false);
  }
  if (!target_) {
    PCL_ERROR ("[pcl_subsym::%s::compute] No input target dataset was given.\n", getClassName ().c_str ());
    return (false);
  }
  if (target_cloud_updated_ && !force_no_recompute_) {
    tree_->setInputCloud (target_);
    target_cloud_updated_ = false;
  }
  if (!pcl::PCLBase<PointSource>::initCompute ())
    return (false);
  for (const auto idx : *indices_)
    if (idx < 0 || static_cast<std::size_t> (idx) >= input_->size ()) {
      PCL_ERROR ("[pcl_subsym::%s::compute] Index %d is not a point of the source cloud (%zu points).\n",
                 getClassName ().c_str (), static_cast<int> (idx), input_->size ());
      return (false);
    }
  return (true);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
void
SubspaceRegistration<PointSource, PointTarget>::align (PointCloudSource& output, const Matrix4& guess)
{
  converged_ = false;
  final_transformation_ = transformation_ = previous_transformation_ = Matrix4::Identity ();
  if (!initCompute ()) {
    fail (output);
    return;
  }
  // As pcl::Registration::align: the output starts as a copy of the source at the indices.
  output.resize (indices_->size ());
  output.header = input_->header;
  if (indices_->size () != input_->size ()) {
    output.width = static_cast<std::uint32_t> (indices_->size ());
    output.height = 1;
  }
  else {
    output.width = input_->width;
    output.height = input_->height;
  }
  output.is_dense = input_->is_dense;
  for (std::size_t i = 0; i < indices_->size (); ++i) {
    output[i] = (*input_)[(*indices_)[i]];
    output[i].data[3] = 1.0f;
  }
  computeTransformation (output, guess);
  this->deinitCompute ();
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
double
SubspaceRegistration<PointSource, PointTarget>::getFitnessScore (double max_range)
{
  if (!target_ || fitted_points_.cols () == 0)
    return (std::numeric_limits<double>::max ());
  pcl::Indices nn_indices (1);
  std::vector<float> nn_dists (1);
  double sum = 0.0;
  std::size_t nr = 0;
  PointTarget query;
  for (Eigen::Index j = 0; j < fitted_points_.cols (); ++j) {
    query.x = static_cast<float> (fitted_points_ (0, j));
    query.y = static_cast<float> (fitted_points_ (1, j));
    query.z = static_cast<float> (fitted_points_ (2, j));
    if (tree_->nearestKSearch (query, 1, nn_indices, nn_dists) < 1)
      continue;
    const double d2 = static_cast<double> (nn_dists[0]);
    if (std::sqrt (d2) <= max_range) {
      sum += d2;
      ++nr;
    }
  }
  return (nr > 0 ? sum / static_cast<double> (nr) : std::numeric_limits<double>::max ());
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
void
SubspaceRegistration<PointSource, PointTarget>::computeTransformation (PointCloudSource& output, const Matrix4& guess)
{
  // ------------------------------------------------------------ validation
  if (!model_ || model_->empty ()) {
    PCL_ERROR ("[pcl_subsym::%s::compute] No subspace model was given (setModel).\n", getClassName ().c_str ());
    fail (output);
    return;
  }
  const SubspaceModel& model = *model_;
  const Eigen::Index n = static_cast<Eigen::Index> (model.getNumberOfPoints ());
  const Eigen::Index d = model.getDimension ();
  if (static_cast<Eigen::Index> (input_->size ()) != n) {
    PCL_ERROR ("[pcl_subsym::%s::compute] The source cloud has %zu points but the model has %ld.\n",
               getClassName ().c_str (), input_->size (), static_cast<long> (n));
    fail (output);
    return;
  }
  if (target_->empty ()) {
    PCL_ERROR ("[pcl_subsym::%s::compute] The target cloud is empty.\n", getClassName ().c_str ());
    fail (output);
    return;
  }
  if (initial_coefficients_.size () != 0 && initial_coefficients_.size () != d) {
    PCL_ERROR ("[pcl_subsym::%s::compute] %ld initial coefficients given, the model has dimension %ld.\n",
               getClassName ().c_str (), static_cast<long> (initial_coefficients_.size ()), static_cast<long> (d));
    fail (output);
    return;
  }
  if (!guess.allFinite () || (initial_coefficients_.size () > 0 && !initial_coefficients_.allFinite ())) {
    PCL_ERROR ("[pcl_subsym::%s::compute] The initial guess or coefficients are not finite.\n",
               getClassName ().c_str ());
    fail (output);
    return;
  }
  if (!(regularization_ >= 0.0) || !std::isfinite (regularization_)) {
    PCL_ERROR ("[pcl_subsym::%s::compute] The regularization weight must be finite and >= 0 (is %g).\n",
               getClassName ().c_str (), regularization_);
    fail (output);
    return;
  }
  if (!(damping_ >= 0.0) || !std::isfinite (damping_) || inner_iterations_ < 1) {
    PCL_ERROR (
        "[pcl_subsym::%s::compute] The damping must be finite and >= 0 (is %g), the inner iterations >= 1 (is %d).\n",
        getClassName ().c_str (), damping_, inner_iterations_);
    fail (output);
    return;
  }
  if (max_iterations_ < 0) {
    PCL_ERROR ("[pcl_subsym::%s::compute] The maximum number of iterations must be >= 0 (is %d).\n",
               getClassName ().c_str (), max_iterations_);
    fail (output);
    return;
  }
  const pcl::Indices& indices = *indices_;
  const std::size_t m = indices.size ();
  for (const auto idx : indices)
    if (idx < 0 || static_cast<Eigen::Index> (idx) >= n) {
      PCL_ERROR ("[pcl_subsym::%s::compute] Index %d is not a model point (the model has %ld).\n",
                 getClassName ().c_str (), static_cast<int> (idx), static_cast<long> (n));
      fail (output);
      return;
    }

  // Target normals: the setter's, else the PointTarget fields, else point-to-point.
  std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>> normals;
  if (use_point_to_plane_) {
    if (target_normals_) {
      if (target_normals_->size () != target_->size ()) {
        PCL_ERROR ("[pcl_subsym::%s::compute] %zu target normals for %zu target points.\n", getClassName ().c_str (),
                   target_normals_->size (), target_->size ());
        fail (output);
        return;
      }
      normals.resize (target_->size ());
      for (std::size_t i = 0; i < target_->size (); ++i)
        normals[i] = (*target_normals_)[i].getNormalVector3fMap ().template cast<double> ();
    }
    else if constexpr (pcl::traits::has_normal_v<PointTarget>) {
      normals.resize (target_->size ());
      for (std::size_t i = 0; i < target_->size (); ++i) {
        const PointTarget& p = (*target_)[i];
        normals[i] = Eigen::Vector3d (p.normal_x, p.normal_y, p.normal_z);
      }
    }
    for (auto& nv : normals) {
      const double len = nv.norm ();
      nv = (std::isfinite (len) && len > 0.0) ? Eigen::Vector3d (nv / len)
                                              : Eigen::Vector3d::Constant (std::numeric_limits<double>::quiet_NaN ());
    }
  }
  const bool point_to_plane = !normals.empty ();

  // ------------------------------------------------------------ model data at the indices
  const Eigen::Matrix3Xd& b0 = model.getMean ();
  const Eigen::MatrixXd& basis = model.getBasis ();
  const double sigma = model.getEffectiveSigma ();
  const Eigen::VectorXd& lambda = model.getEigenvalues ();
  const Eigen::Vector3d model_centroid = b0.rowwise ().mean ();
  const double model_size = std::sqrt ((b0.colwise () - model_centroid).squaredNorm () / static_cast<double> (n));
  const double model_norm = model_size * std::sqrt (static_cast<double> (n)); // |b0 − centroid|

  const double trans_eps2 = (transformation_epsilon_ > 0.0)
                                ? transformation_epsilon_
                                : std::pow (detail::kSubspaceRegistrationRelativeEpsilon * model_size, 2);
  const double rot_eps_cos = (transformation_rotation_epsilon_ > 0.0)
                                 ? transformation_rotation_epsilon_
                                 : std::cos (detail::kSubspaceRegistrationRelativeEpsilon);
  const double coef_eps =
      (coefficient_epsilon_ > 0.0) ? coefficient_epsilon_ : detail::kSubspaceRegistrationRelativeEpsilon * model_norm;

  // Prior: w σ²/(3n) Σ β_k² / (λ_k + σ²) → diagonal weights.
  Eigen::VectorXd prior = Eigen::VectorXd::Zero (d);
  if (regularization_ > 0.0 && sigma > 0.0)
    for (Eigen::Index k = 0; k < d; ++k)
      prior[k] = regularization_ * sigma * sigma / (3.0 * static_cast<double> (n)) / (lambda[k] + sigma * sigma);

  Eigen::VectorXd beta = Eigen::VectorXd::Zero (d);
  if (initial_coefficients_.size () == d && d > 0)
    beta = initial_coefficients_.template cast<double> ();
  const Eigen::Matrix4d guess_d = guess.template cast<double> ();
  Eigen::Matrix3d rot = detail::nearestRotation (guess_d.topLeftCorner<3, 3> ());
  Eigen::Vector3d trans = guess_d.topRightCorner<3, 1> ();

  // Model points at the indices, in the model frame: x_s = b0_s + B_s β.
  Eigen::Matrix3Xd x (3, static_cast<Eigen::Index> (m));
  const auto update_points = [&] () {
    for (std::size_t s = 0; s < m; ++s) {
      const Eigen::Index j = static_cast<Eigen::Index> (indices[s]);
      x.col (static_cast<Eigen::Index> (s)) = b0.col (j);
      if (d > 0)
        x.col (static_cast<Eigen::Index> (s)) += basis.middleRows (3 * j, 3) * beta;
    }
  };

  // Correspondences of the current instance (truncated), as residual rows.
  const double max_d2 = corr_dist_threshold_ * corr_dist_threshold_;
  std::vector<detail::SubspaceRow> rows;
  pcl::Correspondences inliers;
  std::vector<std::size_t> inlier_slots;
  pcl::Indices nn_indices (1);
  std::vector<float> nn_dists (1);
  const auto find_correspondences = [&] () {
    rows.clear ();
    inliers.clear ();
    inlier_slots.clear ();
    PointTarget query;
    for (std::size_t s = 0; s < m; ++s) {
      const Eigen::Vector3d p = rot * x.col (static_cast<Eigen::Index> (s)) + trans;
      query.x = static_cast<float> (p.x ());
      query.y = static_cast<float> (p.y ());
      query.z = static_cast<float> (p.z ());
      if (tree_->nearestKSearch (query, 1, nn_indices, nn_dists) < 1)
        continue;
      const std::size_t ti = static_cast<std::size_t> (nn_indices[0]);
      const PointTarget& tp = (*target_)[ti];
      const Eigen::Vector3d q (tp.x, tp.y, tp.z);
      const double d2 = (p - q).squaredNorm ();
      if (!(d2 <= max_d2))
        continue;
      if (point_to_plane) {
        if (!normals[ti].allFinite ())
          continue;
        rows.push_back ({s, normals[ti], q});
      }
      else
        for (int axis = 0; axis < 3; ++axis)
          rows.push_back ({s, Eigen::Vector3d::Unit (axis), q});
      inliers.emplace_back (indices[s], static_cast<pcl::index_t> (ti), static_cast<float> (d2));
      inlier_slots.push_back (s);
    }
  };

  const auto mean_squared_residual = [&] () {
    double sum = 0.0;
    for (const auto& row : rows) {
      const double r = row.a.dot (rot * x.col (static_cast<Eigen::Index> (row.slot)) + trans - row.q);
      sum += r * r;
    }
    return (rows.empty () ? 0.0 : sum / static_cast<double> (rows.size ()));
  };

  // Trust region of one ICP iteration: the truncation distance, shared by its inner sweeps.
  const double max_step =
      (std::isfinite (corr_dist_threshold_) && corr_dist_threshold_ < 1e30)
          ? corr_dist_threshold_ / static_cast<double> (solver_ == Solver::Joint ? 1 : inner_iterations_)
          : 0.0;

  // Jacobian columns: [ω (3, rotation about c), τ (3), Δβ (d)] of r = a·(R x + t − q).
  const auto solve_step = [&] (bool rigid, bool coefficients, Eigen::Vector3d& omega, Eigen::Vector3d& tau,
                               Eigen::VectorXd& dbeta, const Eigen::Vector3d& c) {
    const Eigen::Index nr_rigid = rigid ? 6 : 0;
    const Eigen::Index nr_coef = coefficients ? d : 0;
    const Eigen::Index u = nr_rigid + nr_coef;
    omega.setZero ();
    tau.setZero ();
    dbeta = Eigen::VectorXd::Zero (d);
    if (u == 0)
      return;
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero (u, u);
    Eigen::VectorXd g = Eigen::VectorXd::Zero (u);
    Eigen::VectorXd jrow (u);
    Eigen::MatrixXd jp (3, u); // ∂p/∂(unknowns), for the damping metric Σ |Δp|²
    std::size_t last_slot = std::numeric_limits<std::size_t>::max ();
    for (const auto& row : rows) {
      const Eigen::Index j = static_cast<Eigen::Index> (indices[row.slot]);
      const Eigen::Vector3d p = rot * x.col (static_cast<Eigen::Index> (row.slot)) + trans;
      const double r = row.a.dot (p - row.q);
      if (rigid) {
        jrow.head<3> () = (p - c).cross (row.a);
        jrow.segment<3> (3) = row.a;
      }
      if (coefficients && d > 0)
        jrow.tail (nr_coef) = basis.middleRows (3 * j, 3).transpose () * (rot.transpose () * row.a);
      a.selfadjointView<Eigen::Lower> ().rankUpdate (jrow);
      g += r * jrow;
      if (damping_ > 0.0 && row.slot != last_slot) // once per point (point-to-point has 3 rows)
      {
        last_slot = row.slot;
        if (rigid) {
          const Eigen::Vector3d pc = p - c;
          jp.leftCols<3> () << 0.0, pc.z (), -pc.y (), -pc.z (), 0.0, pc.x (), pc.y (), -pc.x (), 0.0; // −[p − c]×
          jp.middleCols<3> (3).setIdentity ();
        }
        if (coefficients && d > 0)
          jp.rightCols (nr_coef) = rot * basis.middleRows (3 * j, 3);
        a.selfadjointView<Eigen::Lower> ().rankUpdate (jp.transpose (), damping_);
      }
    }
    if (coefficients && d > 0) {
      a.bottomRightCorner (nr_coef, nr_coef).diagonal () += prior;
      g.tail (nr_coef) += prior.cwiseProduct (beta);
    }
    const Eigen::MatrixXd full = a.selfadjointView<Eigen::Lower> ();
    Eigen::VectorXd delta = detail::solveSemiDefinite (full, -g);
    // Trust region: no model point moves farther than the truncation distance in one step
    // (correspondences are only trusted that far).
    if (max_step > 0.0) {
      double largest = 0.0;
      for (std::size_t s = 0; s < m; ++s) {
        const Eigen::Index j = static_cast<Eigen::Index> (indices[s]);
        Eigen::Vector3d dp = Eigen::Vector3d::Zero ();
        if (rigid)
          dp = delta.head<3> ().cross (rot * x.col (static_cast<Eigen::Index> (s)) + trans - c) + delta.segment<3> (3);
        if (coefficients && d > 0)
          dp += rot * (basis.middleRows (3 * j, 3) * delta.tail (nr_coef));
        largest = std::max (largest, dp.norm ());
      }
      if (largest > max_step)
        delta *= max_step / largest;
    }
    if (rigid) {
      omega = delta.head<3> ();
      tau = delta.segment<3> (3);
    }
    if (coefficients && d > 0)
      dbeta = delta.tail (nr_coef);
  };

  // Applies a rigid increment (rotation ω about c, then translation τ).
  const auto apply_rigid = [&] (const Eigen::Vector3d& omega, const Eigen::Vector3d& tau, const Eigen::Vector3d& c) {
    const double angle = omega.norm ();
    const Eigen::Matrix3d dr =
        (angle > 0.0) ? Eigen::AngleAxisd (angle, omega / angle).toRotationMatrix () : Eigen::Matrix3d::Identity ();
    rot = detail::nearestRotation (dr * rot);
    trans = dr * (trans - c) + c + tau;
  };

  // ------------------------------------------------------------ iterations
  update_points ();
  converged_ = false;
  nr_iterations_ = 0;
  double previous_mse = -1.0;
  Eigen::Matrix4d previous = Eigen::Matrix4d::Identity ();
  for (int iter = 0; iter < max_iterations_; ++iter) {
    find_correspondences ();
    if (inliers.size () < std::max<std::size_t> (1, static_cast<std::size_t> (min_number_correspondences_))) {
      PCL_DEBUG ("[pcl_subsym::%s::compute] Only %zu correspondences within the truncation distance at iteration %d.\n",
                 getClassName ().c_str (), inliers.size (), iter);
      break;
    }
    const double mse = mean_squared_residual ();
    if (euclidean_fitness_epsilon_ > 0.0 && previous_mse > 0.0 &&
        std::abs (mse - previous_mse) <= euclidean_fitness_epsilon_ * previous_mse) {
      converged_ = true;
      break;
    }
    previous_mse = mse;

    const Eigen::Matrix3d rot_before = rot;
    const Eigen::Vector3d centroid_model = x.rowwise ().mean ();
    const Eigen::Vector3d centroid_before = rot * centroid_model + trans;
    const Eigen::VectorXd beta_before = beta;
    previous.setIdentity ();
    previous.topLeftCorner<3, 3> () = rot;
    previous.topRightCorner<3, 1> () = trans;

    Eigen::Vector3d omega, tau;
    Eigen::VectorXd dbeta;
    if (solver_ == Solver::Joint) {
      solve_step (true, true, omega, tau, dbeta, centroid_before);
      apply_rigid (omega, tau, centroid_before);
      beta += dbeta;
    }
    else {
      for (int inner = 0; inner < inner_iterations_; ++inner) {
        const Eigen::Vector3d c = rot * x.rowwise ().mean () + trans;
        solve_step (true, false, omega, tau, dbeta, c);
        apply_rigid (omega, tau, c);
        if (d > 0) {
          // The β subproblem is linear for fixed (R, t) and correspondences: one solve.
          Eigen::Vector3d unused_omega, unused_tau;
          solve_step (false, true, unused_omega, unused_tau, dbeta, c);
          beta += dbeta;
          update_points ();
        }
      }
    }
    update_points ();
    nr_iterations_ = iter + 1;

    if (update_visualizer_) {
      PointCloudSource current;
      current.resize (m);
      for (std::size_t s = 0; s < m; ++s)
        current[s].getVector3fMap () = (rot * x.col (static_cast<Eigen::Index> (s)) + trans).template cast<float> ();
      pcl::Indices src, tgt;
      for (std::size_t c = 0; c < inliers.size (); ++c) {
        src.push_back (static_cast<pcl::index_t> (inlier_slots[c]));
        tgt.push_back (inliers[c].index_match);
      }
      update_visualizer_ (current, src, *target_, tgt);
    }

    // Convergence: centroid motion, rotation angle, coefficient change.
    const Eigen::Vector3d centroid_after = rot * x.rowwise ().mean () + trans;
    const double moved2 = (centroid_after - centroid_before).squaredNorm ();
    const double cos_angle = std::min (1.0, std::max (-1.0, 0.5 * ((rot * rot_before.transpose ()).trace () - 1.0)));
    const double dbeta_norm = (beta - beta_before).norm ();
    if (moved2 <= trans_eps2 && cos_angle >= rot_eps_cos && dbeta_norm <= coef_eps) {
      converged_ = true;
      break;
    }
  }

  // ------------------------------------------------------------ results
  Eigen::Matrix4d final_t = Eigen::Matrix4d::Identity ();
  final_t.topLeftCorner<3, 3> () = rot;
  final_t.topRightCorner<3, 1> () = trans;
  final_transformation_ = final_t.template cast<float> ();
  transformation_ = (final_t * previous.inverse ()).template cast<float> ();
  previous_transformation_ = previous.template cast<float> ();

  find_correspondences ();
  *correspondences_ = inliers;
  fitted_points_ = (rot * x).colwise () + trans;

  result_ = SubspaceFitResult ();
  result_.transformation = final_transformation_;
  result_.coefficients = beta.template cast<float> ();
  result_.converged = converged_;
  result_.iterations = nr_iterations_;
  result_.fitness = (m > 0) ? static_cast<double> (inliers.size ()) / static_cast<double> (m) : 0.0;
  double sum_d2 = 0.0;
  for (const auto& c : inliers)
    sum_d2 += static_cast<double> (c.distance);
  result_.rmse = inliers.empty () ? 0.0 : std::sqrt (sum_d2 / static_cast<double> (inliers.size ()));
  result_.mahalanobis = model.mahalanobisDistanceOfCoefficients (beta, 0.0);

  // Observed shape: the fitted instance (all model points) moved by the residuals of the
  // inlier rows, pulled back into the model frame.
  Eigen::Matrix3Xd observed = model.reconstruct (beta);
  for (const auto& row : rows) {
    const Eigen::Index j = static_cast<Eigen::Index> (indices[row.slot]);
    const Eigen::Vector3d p = rot * x.col (static_cast<Eigen::Index> (row.slot)) + trans;
    observed.col (j) += rot.transpose () * (row.a * row.a.dot (row.q - p));
  }
  result_.observed_mahalanobis = model.mahalanobisDistanceAligned (observed);

  // Output: the fitted instance at the indices (align () copied the other fields).
  for (std::size_t s = 0; s < m; ++s) {
    PointSource& out = output[s];
    out.x = static_cast<float> (fitted_points_ (0, static_cast<Eigen::Index> (s)));
    out.y = static_cast<float> (fitted_points_ (1, static_cast<Eigen::Index> (s)));
    out.z = static_cast<float> (fitted_points_ (2, static_cast<Eigen::Index> (s)));
    if constexpr (pcl::traits::has_normal_v<PointSource>) {
      const Eigen::Vector3d nv = rot * Eigen::Vector3d (out.normal_x, out.normal_y, out.normal_z);
      out.normal_x = static_cast<float> (nv.x ());
      out.normal_y = static_cast<float> (nv.y ());
      out.normal_z = static_cast<float> (nv.z ());
    }
  }
}

} // namespace pcl_subsym

#define PCL_SUBSYM_INSTANTIATE_SubspaceRegistration(S, T) template class pcl_subsym::SubspaceRegistration<S, T>;
