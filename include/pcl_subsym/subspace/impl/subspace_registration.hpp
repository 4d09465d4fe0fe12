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

/** The convergence test of one fit, in the manner of
  * pcl::registration::DefaultConvergenceCriteria: the relative change of the mean squared
  * residual (checked on each iteration's new correspondences, before the step) and the
  * motion of the instance in one iteration (checked after the step). Reaching the iteration
  * limit is not one of its criteria: the caller decides what that means. */
class SubspaceConvergenceCriteria
{
public:
  /** Motion thresholds ≤ 0 are automatic: (1e-6 model_size)² for the squared centroid
    * motion, cos 1e-6 for the rotation, 1e-6 model_norm for the coefficient change; a
    * fitness_epsilon ≤ 0 turns the residual test off. */
  SubspaceConvergenceCriteria (double model_size, double model_norm, double transformation_epsilon,
                               double rotation_epsilon, double coefficient_epsilon, double fitness_epsilon)
    : trans_eps2_ ((transformation_epsilon > 0.0) ? transformation_epsilon
                                                  : std::pow (kSubspaceRegistrationRelativeEpsilon * model_size, 2))
    , rot_eps_cos_ ((rotation_epsilon > 0.0) ? rotation_epsilon : std::cos (kSubspaceRegistrationRelativeEpsilon))
    , coef_eps_ ((coefficient_epsilon > 0.0) ? coefficient_epsilon : kSubspaceRegistrationRelativeEpsilon * model_norm)
    , fitness_eps_ (fitness_epsilon)
  {}

  /** Whether the mean squared residual mse changed by at most fitness_epsilon relative to
    * the previous call's; remembers mse otherwise. */
  bool
  hasResidualConverged (double mse)
  {
    if (fitness_eps_ > 0.0 && previous_mse_ > 0.0 && std::abs (mse - previous_mse_) <= fitness_eps_ * previous_mse_)
      return (true);
    previous_mse_ = mse;
    return (false);
  }

  /** Remembers the instance before an iteration's step. */
  void
  startIteration (const Eigen::Matrix3d& rot, const Eigen::Vector3d& centroid, const Eigen::VectorXd& beta)
  {
    rot_before_ = rot;
    centroid_before_ = centroid;
    beta_before_ = beta;
  }

  /** Whether the step since startIteration moved the centroid, rotated the instance and
    * changed β by at most the thresholds. */
  bool
  hasMotionConverged (const Eigen::Matrix3d& rot, const Eigen::Vector3d& centroid, const Eigen::VectorXd& beta) const
  {
    const double moved2 = (centroid - centroid_before_).squaredNorm ();
    const double cos_angle = std::min (1.0, std::max (-1.0, 0.5 * ((rot * rot_before_.transpose ()).trace () - 1.0)));
    const double dbeta_norm = (beta - beta_before_).norm ();
    return (moved2 <= trans_eps2_ && cos_angle >= rot_eps_cos_ && dbeta_norm <= coef_eps_);
  }

private:
  double trans_eps2_;
  double rot_eps_cos_;
  double coef_eps_;
  double fitness_eps_;
  double previous_mse_ = -1.0;
  Eigen::Matrix3d rot_before_;
  Eigen::Vector3d centroid_before_;
  Eigen::VectorXd beta_before_;
};

} // namespace detail

/** The state of one fit, shared by the steps of computeTransformation. */
template <typename PointSource, typename PointTarget>
struct SubspaceRegistration<PointSource, PointTarget>::FitState
{
  // Fixed for the fit.
  Eigen::Index d = 0; // subspace dimension
  std::size_t m = 0;  // number of model points taking part (the indices)
  // Unit target normals (NaN where unusable); empty for point-to-point.
  std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>> normals;
  bool point_to_plane = false;
  double model_size = 0.0; // RMS distance of the points of b0 from their centroid
  double model_norm = 0.0; // |b0 − centroid|
  Eigen::VectorXd prior;   // diagonal weights of the Mahalanobis prior
  double max_d2 = 0.0;     // squared truncation distance
  double max_step = 0.0;   // trust region of one linearised step (0 = none)
  // The current instance T (b0 + Bβ), and x = b0 + Bβ at the indices (model frame).
  Eigen::VectorXd beta;
  Eigen::Matrix3d rot;
  Eigen::Vector3d trans;
  Eigen::Matrix3Xd x;
  // Correspondences of the current instance, as residual rows.
  std::vector<detail::SubspaceRow> rows;
  pcl::Correspondences inliers;
  std::vector<std::size_t> inlier_slots;
  pcl::Indices nn_indices = pcl::Indices (1);
  std::vector<float> nn_dists = std::vector<float> (1);
};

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
    if (d2 <= max_range) {
      sum += d2;
      ++nr;
    }
  }
  return (nr > 0 ? sum / static_cast<double> (nr) : std::numeric_limits<double>::max ());
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
bool
SubspaceRegistration<PointSource, PointTarget>::checkInputs (const Matrix4& guess) const
{
  if (!model_ || model_->empty ()) {
    PCL_ERROR ("[pcl_subsym::%s::compute] No subspace model was given (setModel).\n", getClassName ().c_str ());
    return (false);
  }
  const Eigen::Index n = static_cast<Eigen::Index> (model_->getNumberOfPoints ());
  const Eigen::Index d = model_->getDimension ();
  if (static_cast<Eigen::Index> (input_->size ()) != n) {
    PCL_ERROR ("[pcl_subsym::%s::compute] The source cloud has %zu points but the model has %ld.\n",
               getClassName ().c_str (), input_->size (), static_cast<long> (n));
    return (false);
  }
  if (target_->empty ()) {
    PCL_ERROR ("[pcl_subsym::%s::compute] The target cloud is empty.\n", getClassName ().c_str ());
    return (false);
  }
  if (initial_coefficients_.size () != 0 && initial_coefficients_.size () != d) {
    PCL_ERROR ("[pcl_subsym::%s::compute] %ld initial coefficients given, the model has dimension %ld.\n",
               getClassName ().c_str (), static_cast<long> (initial_coefficients_.size ()), static_cast<long> (d));
    return (false);
  }
  if (!guess.allFinite () || (initial_coefficients_.size () > 0 && !initial_coefficients_.allFinite ())) {
    PCL_ERROR ("[pcl_subsym::%s::compute] The initial guess or coefficients are not finite.\n",
               getClassName ().c_str ());
    return (false);
  }
  if (!(regularization_ >= 0.0) || !std::isfinite (regularization_)) {
    PCL_ERROR ("[pcl_subsym::%s::compute] The regularization weight must be finite and >= 0 (is %g).\n",
               getClassName ().c_str (), regularization_);
    return (false);
  }
  if (!(damping_ >= 0.0) || !std::isfinite (damping_) || inner_iterations_ < 1) {
    PCL_ERROR (
        "[pcl_subsym::%s::compute] The damping must be finite and >= 0 (is %g), the inner iterations >= 1 (is %d).\n",
        getClassName ().c_str (), damping_, inner_iterations_);
    return (false);
  }
  if (max_iterations_ < 0) {
    PCL_ERROR ("[pcl_subsym::%s::compute] The maximum number of iterations must be >= 0 (is %d).\n",
               getClassName ().c_str (), max_iterations_);
    return (false);
  }
  for (const auto idx : *indices_)
    if (idx < 0 || static_cast<Eigen::Index> (idx) >= n) {
      PCL_ERROR ("[pcl_subsym::%s::compute] Index %d is not a model point (the model has %ld).\n",
                 getClassName ().c_str (), static_cast<int> (idx), static_cast<long> (n));
      return (false);
    }
  return (true);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
bool
SubspaceRegistration<PointSource, PointTarget>::loadTargetNormals (FitState& fit) const
{
  // Target normals: the setter's, else the PointTarget fields, else point-to-point.
  auto& normals = fit.normals;
  normals.clear ();
  if (use_point_to_plane_) {
    if (target_normals_) {
      if (target_normals_->size () != target_->size ()) {
        PCL_ERROR ("[pcl_subsym::%s::compute] %zu target normals for %zu target points.\n", getClassName ().c_str (),
                   target_normals_->size (), target_->size ());
        return (false);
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
  fit.point_to_plane = !normals.empty ();
  return (true);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
void
SubspaceRegistration<PointSource, PointTarget>::initialiseFit (const Matrix4& guess, FitState& fit) const
{
  const SubspaceModel& model = *model_;
  const Eigen::Index n = static_cast<Eigen::Index> (model.getNumberOfPoints ());
  const Eigen::Index d = model.getDimension ();
  fit.d = d;
  fit.m = indices_->size ();

  const Eigen::Matrix3Xd& b0 = model.getMean ();
  const double sigma = model.getEffectiveSigma ();
  const Eigen::VectorXd& lambda = model.getEigenvalues ();
  const Eigen::Vector3d model_centroid = b0.rowwise ().mean ();
  fit.model_size = std::sqrt ((b0.colwise () - model_centroid).squaredNorm () / static_cast<double> (n));
  fit.model_norm = fit.model_size * std::sqrt (static_cast<double> (n)); // |b0 − centroid|

  // Prior: w σ²/(3n) Σ β_k² / (λ_k + σ²) → diagonal weights.
  fit.prior = Eigen::VectorXd::Zero (d);
  if (regularization_ > 0.0 && sigma > 0.0)
    for (Eigen::Index k = 0; k < d; ++k)
      fit.prior[k] = regularization_ * sigma * sigma / (3.0 * static_cast<double> (n)) / (lambda[k] + sigma * sigma);

  fit.beta = Eigen::VectorXd::Zero (d);
  if (initial_coefficients_.size () == d && d > 0)
    fit.beta = initial_coefficients_.template cast<double> ();
  const Eigen::Matrix4d guess_d = guess.template cast<double> ();
  fit.rot = detail::nearestRotation (guess_d.topLeftCorner<3, 3> ());
  fit.trans = guess_d.topRightCorner<3, 1> ();
  fit.x.resize (3, static_cast<Eigen::Index> (fit.m));

  fit.max_d2 = corr_dist_threshold_ * corr_dist_threshold_;
  // Trust region of one ICP iteration: the truncation distance, shared by its inner sweeps.
  fit.max_step = (std::isfinite (corr_dist_threshold_) && corr_dist_threshold_ < 1e30)
                     ? corr_dist_threshold_ / static_cast<double> (solver_ == Solver::Joint ? 1 : inner_iterations_)
                     : 0.0;
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
void
SubspaceRegistration<PointSource, PointTarget>::updatePoints (FitState& fit) const
{
  const Eigen::Matrix3Xd& b0 = model_->getMean ();
  const Eigen::MatrixXd& basis = model_->getBasis ();
  for (std::size_t s = 0; s < fit.m; ++s) {
    const Eigen::Index j = static_cast<Eigen::Index> ((*indices_)[s]);
    fit.x.col (static_cast<Eigen::Index> (s)) = b0.col (j);
    if (fit.d > 0)
      fit.x.col (static_cast<Eigen::Index> (s)) += basis.middleRows (3 * j, 3) * fit.beta;
  }
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
void
SubspaceRegistration<PointSource, PointTarget>::findCorrespondences (FitState& fit) const
{
  fit.rows.clear ();
  fit.inliers.clear ();
  fit.inlier_slots.clear ();
  PointTarget query;
  for (std::size_t s = 0; s < fit.m; ++s) {
    const Eigen::Vector3d p = fit.rot * fit.x.col (static_cast<Eigen::Index> (s)) + fit.trans;
    query.x = static_cast<float> (p.x ());
    query.y = static_cast<float> (p.y ());
    query.z = static_cast<float> (p.z ());
    if (tree_->nearestKSearch (query, 1, fit.nn_indices, fit.nn_dists) < 1)
      continue;
    const std::size_t ti = static_cast<std::size_t> (fit.nn_indices[0]);
    const PointTarget& tp = (*target_)[ti];
    const Eigen::Vector3d q (tp.x, tp.y, tp.z);
    const double d2 = (p - q).squaredNorm ();
    if (!(d2 <= fit.max_d2))
      continue;
    if (fit.point_to_plane) {
      if (!fit.normals[ti].allFinite ())
        continue;
      fit.rows.push_back ({s, fit.normals[ti], q});
    }
    else
      for (int axis = 0; axis < 3; ++axis)
        fit.rows.push_back ({s, Eigen::Vector3d::Unit (axis), q});
    fit.inliers.emplace_back ((*indices_)[s], static_cast<pcl::index_t> (ti), static_cast<float> (d2));
    fit.inlier_slots.push_back (s);
  }
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
double
SubspaceRegistration<PointSource, PointTarget>::meanSquaredResidual (const FitState& fit) const
{
  double sum = 0.0;
  for (const auto& row : fit.rows) {
    const double r = row.a.dot (fit.rot * fit.x.col (static_cast<Eigen::Index> (row.slot)) + fit.trans - row.q);
    sum += r * r;
  }
  return (fit.rows.empty () ? 0.0 : sum / static_cast<double> (fit.rows.size ()));
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
void
SubspaceRegistration<PointSource, PointTarget>::solveStep (const FitState& fit, bool rigid, bool coefficients,
                                                           Eigen::Vector3d& omega, Eigen::Vector3d& tau,
                                                           Eigen::VectorXd& dbeta, const Eigen::Vector3d& c) const
{
  // Jacobian columns: [ω (3, rotation about c), τ (3), Δβ (d)] of r = a·(R x + t − q).
  const Eigen::MatrixXd& basis = model_->getBasis ();
  const Eigen::Index d = fit.d;
  const Eigen::Matrix3d& rot = fit.rot;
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
  for (const auto& row : fit.rows) {
    const Eigen::Index j = static_cast<Eigen::Index> ((*indices_)[row.slot]);
    const Eigen::Vector3d p = rot * fit.x.col (static_cast<Eigen::Index> (row.slot)) + fit.trans;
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
    a.bottomRightCorner (nr_coef, nr_coef).diagonal () += fit.prior;
    g.tail (nr_coef) += fit.prior.cwiseProduct (fit.beta);
  }
  const Eigen::MatrixXd full = a.selfadjointView<Eigen::Lower> ();
  Eigen::VectorXd delta = detail::solveSemiDefinite (full, -g);
  limitStep (fit, rigid, coefficients, c, delta);
  if (rigid) {
    omega = delta.head<3> ();
    tau = delta.segment<3> (3);
  }
  if (coefficients && d > 0)
    dbeta = delta.tail (nr_coef);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
void
SubspaceRegistration<PointSource, PointTarget>::limitStep (const FitState& fit, bool rigid, bool coefficients,
                                                           const Eigen::Vector3d& c, Eigen::VectorXd& delta) const
{
  // Trust region: no model point moves farther than the truncation distance in one step
  // (correspondences are only trusted that far).
  if (!(fit.max_step > 0.0))
    return;
  const Eigen::MatrixXd& basis = model_->getBasis ();
  const Eigen::Index nr_coef = coefficients ? fit.d : 0;
  double largest = 0.0;
  for (std::size_t s = 0; s < fit.m; ++s) {
    const Eigen::Index j = static_cast<Eigen::Index> ((*indices_)[s]);
    Eigen::Vector3d dp = Eigen::Vector3d::Zero ();
    if (rigid)
      dp = delta.head<3> ().cross (fit.rot * fit.x.col (static_cast<Eigen::Index> (s)) + fit.trans - c) +
           delta.segment<3> (3);
    if (coefficients && fit.d > 0)
      dp += fit.rot * (basis.middleRows (3 * j, 3) * delta.tail (nr_coef));
    largest = std::max (largest, dp.norm ());
  }
  if (largest > fit.max_step)
    delta *= fit.max_step / largest;
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
void
SubspaceRegistration<PointSource, PointTarget>::applyRigid (FitState& fit, const Eigen::Vector3d& omega,
                                                            const Eigen::Vector3d& tau, const Eigen::Vector3d& c) const
{
  // Rotation ω about c, then translation τ; the rotation is exact (not linearised).
  const double angle = omega.norm ();
  const Eigen::Matrix3d dr =
      (angle > 0.0) ? Eigen::AngleAxisd (angle, omega / angle).toRotationMatrix () : Eigen::Matrix3d::Identity ();
  fit.rot = detail::nearestRotation (dr * fit.rot);
  fit.trans = dr * (fit.trans - c) + c + tau;
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
void
SubspaceRegistration<PointSource, PointTarget>::estimateTransformation (FitState& fit,
                                                                        const Eigen::Vector3d& centroid) const
{
  Eigen::Vector3d omega, tau;
  Eigen::VectorXd dbeta;
  if (solver_ == Solver::Joint) {
    solveStep (fit, true, true, omega, tau, dbeta, centroid);
    applyRigid (fit, omega, tau, centroid);
    fit.beta += dbeta;
  }
  else {
    for (int inner = 0; inner < inner_iterations_; ++inner) {
      const Eigen::Vector3d c = fit.rot * fit.x.rowwise ().mean () + fit.trans;
      solveStep (fit, true, false, omega, tau, dbeta, c);
      applyRigid (fit, omega, tau, c);
      if (fit.d > 0) {
        // The β subproblem is linear for fixed (R, t) and correspondences: one solve.
        Eigen::Vector3d unused_omega, unused_tau;
        solveStep (fit, false, true, unused_omega, unused_tau, dbeta, c);
        fit.beta += dbeta;
        updatePoints (fit);
      }
    }
  }
  updatePoints (fit);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
void
SubspaceRegistration<PointSource, PointTarget>::showIteration (const FitState& fit) const
{
  PointCloudSource current;
  current.resize (fit.m);
  for (std::size_t s = 0; s < fit.m; ++s)
    current[s].getVector3fMap () =
        (fit.rot * fit.x.col (static_cast<Eigen::Index> (s)) + fit.trans).template cast<float> ();
  pcl::Indices src, tgt;
  for (std::size_t c = 0; c < fit.inliers.size (); ++c) {
    src.push_back (static_cast<pcl::index_t> (fit.inlier_slots[c]));
    tgt.push_back (fit.inliers[c].index_match);
  }
  update_visualizer_ (current, src, *target_, tgt);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
void
SubspaceRegistration<PointSource, PointTarget>::computeTransformation (PointCloudSource& output, const Matrix4& guess)
{
  // Validated here and not only in initCompute (), because PCL's Registration::align, which
  // runs when align () is called through a base-class pointer, calls this directly.
  FitState fit;
  if (!checkInputs (guess) || !loadTargetNormals (fit)) {
    fail (output);
    return;
  }
  initialiseFit (guess, fit);
  detail::SubspaceConvergenceCriteria convergence (fit.model_size, fit.model_norm, transformation_epsilon_,
                                                   transformation_rotation_epsilon_, coefficient_epsilon_,
                                                   euclidean_fitness_epsilon_);

  updatePoints (fit);
  converged_ = false;
  nr_iterations_ = 0;
  Eigen::Matrix4d previous = Eigen::Matrix4d::Identity ();
  for (int iter = 0; iter < max_iterations_; ++iter) {
    findCorrespondences (fit);
    if (fit.inliers.size () < std::max<std::size_t> (1, static_cast<std::size_t> (min_number_correspondences_))) {
      PCL_DEBUG ("[pcl_subsym::%s::compute] Only %zu correspondences within the truncation distance at iteration %d.\n",
                 getClassName ().c_str (), fit.inliers.size (), iter);
      break;
    }
    if (convergence.hasResidualConverged (meanSquaredResidual (fit))) {
      converged_ = true;
      break;
    }

    const Eigen::Vector3d centroid_model = fit.x.rowwise ().mean ();
    const Eigen::Vector3d centroid_before = fit.rot * centroid_model + fit.trans;
    convergence.startIteration (fit.rot, centroid_before, fit.beta);
    previous.setIdentity ();
    previous.topLeftCorner<3, 3> () = fit.rot;
    previous.topRightCorner<3, 1> () = fit.trans;

    estimateTransformation (fit, centroid_before);
    nr_iterations_ = iter + 1;
    if (update_visualizer_)
      showIteration (fit);

    const Eigen::Vector3d centroid_after = fit.rot * fit.x.rowwise ().mean () + fit.trans;
    if (convergence.hasMotionConverged (fit.rot, centroid_after, fit.beta)) {
      converged_ = true;
      break;
    }
  }
  storeResult (fit, previous, output);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointSource, typename PointTarget>
void
SubspaceRegistration<PointSource, PointTarget>::storeResult (FitState& fit, const Eigen::Matrix4d& previous,
                                                             PointCloudSource& output)
{
  const SubspaceModel& model = *model_;
  Eigen::Matrix4d final_t = Eigen::Matrix4d::Identity ();
  final_t.topLeftCorner<3, 3> () = fit.rot;
  final_t.topRightCorner<3, 1> () = fit.trans;
  final_transformation_ = final_t.template cast<float> ();
  transformation_ = (final_t * previous.inverse ()).template cast<float> ();
  previous_transformation_ = previous.template cast<float> ();

  findCorrespondences (fit);
  *correspondences_ = fit.inliers;
  fitted_points_ = (fit.rot * fit.x).colwise () + fit.trans;

  result_ = SubspaceFitResult ();
  result_.transformation = final_transformation_;
  result_.coefficients = fit.beta.template cast<float> ();
  result_.converged = converged_;
  result_.iterations = nr_iterations_;
  result_.fitness = (fit.m > 0) ? static_cast<double> (fit.inliers.size ()) / static_cast<double> (fit.m) : 0.0;
  double sum_d2 = 0.0;
  for (const auto& c : fit.inliers)
    sum_d2 += static_cast<double> (c.distance);
  result_.rmse = fit.inliers.empty () ? 0.0 : std::sqrt (sum_d2 / static_cast<double> (fit.inliers.size ()));
  result_.mahalanobis = model.mahalanobisDistanceOfCoefficients (fit.beta, 0.0);

  // Observed shape: the fitted instance (all model points) moved by the residuals of the
  // inlier rows, pulled back into the model frame.
  Eigen::Matrix3Xd observed = model.reconstruct (fit.beta);
  for (const auto& row : fit.rows) {
    const Eigen::Index j = static_cast<Eigen::Index> ((*indices_)[row.slot]);
    const Eigen::Vector3d p = fit.rot * fit.x.col (static_cast<Eigen::Index> (row.slot)) + fit.trans;
    observed.col (j) += fit.rot.transpose () * (row.a * row.a.dot (row.q - p));
  }
  result_.observed_mahalanobis = model.mahalanobisDistanceAligned (observed);

  // Output: the fitted instance at the indices (align () copied the other fields).
  for (std::size_t s = 0; s < fit.m; ++s) {
    PointSource& out = output[s];
    out.x = static_cast<float> (fitted_points_ (0, static_cast<Eigen::Index> (s)));
    out.y = static_cast<float> (fitted_points_ (1, static_cast<Eigen::Index> (s)));
    out.z = static_cast<float> (fitted_points_ (2, static_cast<Eigen::Index> (s)));
    if constexpr (pcl::traits::has_normal_v<PointSource>) {
      const Eigen::Vector3d nv = fit.rot * Eigen::Vector3d (out.normal_x, out.normal_y, out.normal_z);
      out.normal_x = static_cast<float> (nv.x ());
      out.normal_y = static_cast<float> (nv.y ());
      out.normal_z = static_cast<float> (nv.z ());
    }
  }
}

} // namespace pcl_subsym

#define PCL_SUBSYM_INSTANTIATE_SubspaceRegistration(S, T) template class pcl_subsym::SubspaceRegistration<S, T>;
