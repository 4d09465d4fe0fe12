/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * SubspaceModel: generalized Procrustes + PCA (Berner et al. 2011, Eq. 1), see
 * subspace_model.h for the definitions.
 */
#include <pcl_subsym/subspace/subspace_model.h>

#include <pcl/console/print.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry> // umeyama

#include <algorithm>
#include <cmath>
#include <limits>

namespace pcl_subsym
{
namespace
{

/** The rotation R ∈ SO(3) minimising |R a − b|² for centred 3×n point sets a and b:
  * Umeyama's least-squares fit without scaling (reflections excluded). */
Eigen::Matrix3d
bestRotation (const Eigen::Matrix3Xd& a, const Eigen::Matrix3Xd& b)
{
  return (Eigen::umeyama (a, b, false).topLeftCorner<3, 3> ());
}

/** The long vector (x1 y1 z1 x2 …) of a 3×n shape, as a read-only map. */
inline Eigen::Map<const Eigen::VectorXd>
asVector (const Eigen::Matrix3Xd& shape)
{
  return (Eigen::Map<const Eigen::VectorXd> (shape.data (), 3 * shape.cols ()));
}

/** Relative size below which an eigenvalue counts as numerically zero. */
constexpr double kZeroEigenvalueRelative = 1e-12;
/** Size relative to |b0|² below which an eigenvalue counts as zero variation. */
constexpr double kZeroEigenvalueAbsolute = 1e-20;
/** Tolerance of the orthonormality check of setFromBasis. */
constexpr double kOrthonormalTolerance = 1e-6;
/** Default σ relative to the norm of the centred mean. */
constexpr double kDefaultRelativeSigma = 0.01;

} // namespace

//////////////////////////////////////////////////////////////////////////////////////////////
Eigen::Matrix4d
estimateRigidTransform (const Eigen::Matrix3Xd& from, const Eigen::Matrix3Xd& to)
{
  if (from.cols () == 0 || from.cols () != to.cols ())
    return (Eigen::Matrix4d::Identity ());
  return (Eigen::umeyama (from, to, false));
}

//////////////////////////////////////////////////////////////////////////////////////////////
SubspaceModel::SubspaceModel ()
  : relative_eigenvalue_threshold_ (0.1)
  , max_dimension_ (-1)
  , sigma_ (0.0)
  , relative_sigma_floor_ (kDefaultRelativeSigma)
  , pca_method_ (PcaMethod::Automatic)
  , max_procrustes_iterations_ (100)
  , procrustes_tolerance_ (1e-12)
  , mean_ (3, 0)
  , basis_ (0, 0)
  , procrustes_iterations_ (0)
{}

//////////////////////////////////////////////////////////////////////////////////////////////
double
SubspaceModel::getEffectiveSigma () const
{
  if (sigma_ > 0.0)
    return (sigma_);
  if (empty ())
    return (0.0);
  // b0 of a model built from examples is centred by construction (generalized
  // Procrustes); a mean given to setFromBasis may not be.
  double size = mean_.norm ();
  if (aligned_examples_.empty ()) {
    const Eigen::Vector3d c = mean_.rowwise ().mean ();
    size = (mean_.colwise () - c).norm ();
  }
  return (std::max ({relative_sigma_floor_ * size, sigma_floor_, getResidualSigma ()}));
}

//////////////////////////////////////////////////////////////////////////////////////////////
double
SubspaceModel::getResidualSigma () const
{
  const double k = static_cast<double> (aligned_examples_.size ());
  if (k < 2.0)
    return (0.0);
  double discarded = 0.0;
  for (Eigen::Index j = getDimension (); j < all_eigenvalues_.size (); ++j)
    discarded += std::max (all_eigenvalues_[j], 0.0);
  return (std::sqrt (discarded * (k - 1.0) / k));
}

//////////////////////////////////////////////////////////////////////////////////////////////
void
SubspaceModel::clear ()
{
  mean_.resize (3, 0);
  basis_.resize (0, 0);
  eigenvalues_.resize (0);
  all_eigenvalues_.resize (0);
  example_transforms_.clear ();
  example_coefficients_.resize (0, 0);
  aligned_examples_.clear ();
  procrustes_iterations_ = 0;
}

//////////////////////////////////////////////////////////////////////////////////////////////
bool
SubspaceModel::validateParameters () const
{
  if (!(relative_eigenvalue_threshold_ >= 0.0 && relative_eigenvalue_threshold_ <= 1.0)) {
    PCL_ERROR ("[pcl_subsym::SubspaceModel::build] Relative eigenvalue threshold must be in [0, 1] (is %g).\n",
               relative_eigenvalue_threshold_);
    return (false);
  }
  if (!std::isfinite (sigma_) || sigma_ < 0.0) {
    PCL_ERROR ("[pcl_subsym::SubspaceModel::build] Sigma must be finite and >= 0 (is %g).\n", sigma_);
    return (false);
  }
  if (!std::isfinite (relative_sigma_floor_) || relative_sigma_floor_ < 0.0) {
    PCL_ERROR ("[pcl_subsym::SubspaceModel::build] The relative sigma floor must be finite and >= 0 (is %g).\n",
               relative_sigma_floor_);
    return (false);
  }
  if (!std::isfinite (sigma_floor_) || sigma_floor_ < 0.0) {
    PCL_ERROR ("[pcl_subsym::SubspaceModel::build] The sigma floor must be finite and >= 0 (is %g).\n", sigma_floor_);
    return (false);
  }
  if (max_procrustes_iterations_ < 1) {
    PCL_ERROR ("[pcl_subsym::SubspaceModel::build] Procrustes iterations must be >= 1 (is %d).\n",
               max_procrustes_iterations_);
    return (false);
  }
  if (!(procrustes_tolerance_ >= 0.0) || !std::isfinite (procrustes_tolerance_)) {
    PCL_ERROR ("[pcl_subsym::SubspaceModel::build] Procrustes tolerance must be finite and >= 0 (is %g).\n",
               procrustes_tolerance_);
    return (false);
  }
  return (true);
}

//////////////////////////////////////////////////////////////////////////////////////////////
bool
SubspaceModel::build (const ShapeList& shapes)
{
  clear ();
  if (!validateParameters ())
    return (false);
  if (shapes.empty ()) {
    PCL_ERROR ("[pcl_subsym::SubspaceModel::build] No example shapes given.\n");
    return (false);
  }
  const Eigen::Index n = shapes.front ().cols ();
  if (n == 0) {
    PCL_ERROR ("[pcl_subsym::SubspaceModel::build] Example 0 has no points.\n");
    return (false);
  }
  for (std::size_t i = 0; i < shapes.size (); ++i) {
    if (shapes[i].cols () != n) {
      PCL_ERROR ("[pcl_subsym::SubspaceModel::build] Example %zu has %ld points, expected %ld (shapes must be in "
                 "correspondence).\n",
                 i, static_cast<long> (shapes[i].cols ()), static_cast<long> (n));
      return (false);
    }
    if (!shapes[i].allFinite ()) {
      PCL_ERROR ("[pcl_subsym::SubspaceModel::build] Example %zu has non-finite coordinates.\n", i);
      return (false);
    }
  }
  return (buildImpl (shapes));
}

//////////////////////////////////////////////////////////////////////////////////////////////
bool
SubspaceModel::buildFromVectors (const Eigen::MatrixXd& vectors)
{
  if (vectors.rows () % 3 != 0) {
    clear ();
    PCL_ERROR ("[pcl_subsym::SubspaceModel::buildFromVectors] The vectors have %ld rows, not a multiple of 3.\n",
               static_cast<long> (vectors.rows ()));
    return (false);
  }
  const Eigen::Index n = vectors.rows () / 3;
  ShapeList shapes;
  shapes.reserve (static_cast<std::size_t> (vectors.cols ()));
  for (Eigen::Index i = 0; i < vectors.cols (); ++i)
    shapes.push_back (Eigen::Map<const Shape> (vectors.col (i).data (), 3, n));
  return (build (shapes));
}

//////////////////////////////////////////////////////////////////////////////////////////////
bool
SubspaceModel::buildImpl (const ShapeList& shapes)
{
  const std::size_t k = shapes.size ();
  const Eigen::Index n = shapes.front ().cols ();
  const Eigen::Index dim = 3 * n;

  // ---- generalized Procrustes: centre, rotate onto the mean, re-average, fix the gauge.
  std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>> centroids (k);
  ShapeList centred (k);
  for (std::size_t i = 0; i < k; ++i) {
    centroids[i] = shapes[i].rowwise ().mean ();
    centred[i] = shapes[i].colwise () - centroids[i];
  }
  Shape mean = centred.front ();
  Shape accumulator (3, n);
  procrustes_iterations_ = 0;
  for (int it = 1; it <= max_procrustes_iterations_; ++it) {
    accumulator.setZero ();
    for (std::size_t i = 0; i < k; ++i)
      accumulator.noalias () += bestRotation (centred[i], mean) * centred[i];
    accumulator /= static_cast<double> (k);
    // Gauge: keep the mean oriented like the first example (no drift of the frame).
    accumulator = bestRotation (accumulator, centred.front ()) * accumulator;
    const double change = (accumulator - mean).norm ();
    mean.swap (accumulator);
    procrustes_iterations_ = it;
    if (change <= procrustes_tolerance_ * mean.norm ())
      break;
  }

  std::vector<Eigen::Matrix3d, Eigen::aligned_allocator<Eigen::Matrix3d>> rotations (k);
  aligned_examples_.resize (k);
  mean_ = Shape::Zero (3, n);
  for (std::size_t i = 0; i < k; ++i) {
    rotations[i] = bestRotation (centred[i], mean);
    aligned_examples_[i] = rotations[i] * centred[i];
    mean_ += aligned_examples_[i];
  }
  mean_ /= static_cast<double> (k);

  // ---- PCA of the aligned long vectors around b0.
  const Eigen::Map<const Eigen::VectorXd> b0 = asVector (mean_);
  Eigen::MatrixXd x (dim, static_cast<Eigen::Index> (k));
  for (std::size_t i = 0; i < k; ++i)
    x.col (static_cast<Eigen::Index> (i)) = asVector (aligned_examples_[i]) - b0;
  const double denom = static_cast<double> (std::max<std::size_t> (k - 1, 1));

  PcaMethod method = pca_method_;
  if (method == PcaMethod::Automatic)
    method = (static_cast<Eigen::Index> (k) < dim) ? PcaMethod::Gram : PcaMethod::Covariance;

  const Eigen::Index nr_values = std::min<Eigen::Index> (static_cast<Eigen::Index> (k), dim);
  all_eigenvalues_.resize (nr_values);
  Eigen::MatrixXd vectors; // eigenvectors (Gram: in R^k; covariance: in R^{3n}), descending
  if (method == PcaMethod::Gram) {
    const Eigen::MatrixXd gram = (x.transpose () * x) / denom;
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es (gram);
    const Eigen::Index m = gram.rows ();
    vectors.resize (m, nr_values);
    for (Eigen::Index j = 0; j < nr_values; ++j) {
      all_eigenvalues_[j] = std::max (0.0, es.eigenvalues ()[m - 1 - j]);
      vectors.col (j) = es.eigenvectors ().col (m - 1 - j);
    }
  }
  else {
    const Eigen::MatrixXd cov = (x * x.transpose ()) / denom;
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es (cov);
    vectors.resize (dim, nr_values);
    for (Eigen::Index j = 0; j < nr_values; ++j) {
      all_eigenvalues_[j] = std::max (0.0, es.eigenvalues ()[dim - 1 - j]);
      vectors.col (j) = es.eigenvectors ().col (dim - 1 - j);
    }
  }

  // ---- mode selection: ≥ threshold × largest, numerically non-zero, capped.
  const double largest = (nr_values > 0) ? all_eigenvalues_[0] : 0.0;
  const double zero_level =
      std::max (kZeroEigenvalueRelative * largest, kZeroEigenvalueAbsolute * mean_.squaredNorm ());
  Eigen::Index d = 0;
  while (d < nr_values && (max_dimension_ < 0 || d < max_dimension_) &&
         all_eigenvalues_[d] >= relative_eigenvalue_threshold_ * largest && all_eigenvalues_[d] > zero_level)
    ++d;

  eigenvalues_ = all_eigenvalues_.head (d);
  basis_.resize (dim, d);
  for (Eigen::Index j = 0; j < d; ++j) {
    Eigen::VectorXd b;
    if (method == PcaMethod::Gram)
      b = (x * vectors.col (j)) / std::sqrt (all_eigenvalues_[j] * denom); // |X v|² = μ·denom
    else
      b = vectors.col (j);
    b.normalize ();
    // Deterministic sign: the entry of largest magnitude is positive.
    Eigen::Index imax = 0;
    b.cwiseAbs ().maxCoeff (&imax);
    if (b[imax] < 0.0)
      b = -b;
    basis_.col (j) = b;
  }

  example_coefficients_ = basis_.transpose () * x;
  example_transforms_.resize (k);
  for (std::size_t i = 0; i < k; ++i) {
    Eigen::Matrix4d t = Eigen::Matrix4d::Identity ();
    t.topLeftCorner<3, 3> () = rotations[i].transpose ();
    t.topRightCorner<3, 1> () = centroids[i];
    example_transforms_[i] = t;
  }
  return (true);
}

//////////////////////////////////////////////////////////////////////////////////////////////
bool
SubspaceModel::setFromBasis (const Shape& mean, const Eigen::MatrixXd& basis, const Eigen::VectorXd& eigenvalues)
{
  clear ();
  const Eigen::Index n = mean.cols ();
  if (n == 0 || !mean.allFinite ()) {
    PCL_ERROR ("[pcl_subsym::SubspaceModel::setFromBasis] The mean shape is empty or not finite.\n");
    return (false);
  }
  if (basis.rows () != 3 * n || !basis.allFinite ()) {
    PCL_ERROR (
        "[pcl_subsym::SubspaceModel::setFromBasis] The basis must be 3n x d (3n = %ld) and finite (is %ld x %ld).\n",
        static_cast<long> (3 * n), static_cast<long> (basis.rows ()), static_cast<long> (basis.cols ()));
    return (false);
  }
  if (eigenvalues.size () != basis.cols () || !eigenvalues.allFinite () ||
      (eigenvalues.size () > 0 && eigenvalues.minCoeff () < 0.0)) {
    PCL_ERROR ("[pcl_subsym::SubspaceModel::setFromBasis] Need %ld finite, non-negative eigenvalues (got %ld).\n",
               static_cast<long> (basis.cols ()), static_cast<long> (eigenvalues.size ()));
    return (false);
  }
  if (basis.cols () > 0) {
    const Eigen::MatrixXd gram = basis.transpose () * basis;
    const double err = (gram - Eigen::MatrixXd::Identity (basis.cols (), basis.cols ())).cwiseAbs ().maxCoeff ();
    if (err > kOrthonormalTolerance) {
      PCL_ERROR (
          "[pcl_subsym::SubspaceModel::setFromBasis] The basis columns are not orthonormal (|B^T B - I| = %g).\n", err);
      return (false);
    }
  }
  mean_ = mean;
  basis_ = basis;
  eigenvalues_ = eigenvalues;
  all_eigenvalues_ = eigenvalues;
  example_coefficients_.resize (basis.cols (), 0);
  return (true);
}

//////////////////////////////////////////////////////////////////////////////////////////////
Eigen::VectorXd
SubspaceModel::getMeanVector () const
{
  return (asVector (mean_));
}

//////////////////////////////////////////////////////////////////////////////////////////////
SubspaceModel::Shape
SubspaceModel::getMode (int k) const
{
  if (k < 0 || k >= getDimension ())
    return (Shape (3, 0));
  return (Eigen::Map<const Shape> (basis_.col (k).data (), 3, mean_.cols ()));
}

//////////////////////////////////////////////////////////////////////////////////////////////
SubspaceModel::Shape
SubspaceModel::reconstruct (const Eigen::VectorXd& coefficients) const
{
  if (coefficients.size () == 0)
    return (mean_);
  if (coefficients.size () != basis_.cols ())
    return (Shape (3, 0));
  const Eigen::VectorXd v = asVector (mean_) + basis_ * coefficients;
  return (Eigen::Map<const Shape> (v.data (), 3, mean_.cols ()));
}

//////////////////////////////////////////////////////////////////////////////////////////////
SubspaceModel::Shape
SubspaceModel::reconstruct (const Eigen::VectorXd& coefficients, const Eigen::Matrix4d& transformation) const
{
  Shape s = reconstruct (coefficients);
  if (s.cols () == 0)
    return (s);
  s = (transformation.topLeftCorner<3, 3> () * s).colwise () + transformation.topRightCorner<3, 1> ();
  return (s);
}

//////////////////////////////////////////////////////////////////////////////////////////////
Eigen::VectorXd
SubspaceModel::projectAligned (const Shape& shape) const
{
  if (empty () || shape.cols () != mean_.cols ())
    return (Eigen::VectorXd ());
  return (basis_.transpose () * (asVector (shape) - asVector (mean_)));
}

//////////////////////////////////////////////////////////////////////////////////////////////
SubspaceModel::Projection
SubspaceModel::project (const Shape& shape) const
{
  Projection p;
  if (empty () || shape.cols () != mean_.cols ()) {
    p.residual = p.mahalanobis = std::numeric_limits<double>::infinity ();
    return (p);
  }
  p.transformation = estimateRigidTransform (mean_, shape);
  const Eigen::Matrix3d r = p.transformation.topLeftCorner<3, 3> ();
  const Eigen::Vector3d t = p.transformation.topRightCorner<3, 1> ();
  const Shape aligned = r.transpose () * (shape.colwise () - t);
  const Eigen::VectorXd delta = asVector (aligned) - asVector (mean_);
  p.coefficients = basis_.transpose () * delta;
  p.residual = (delta - basis_ * p.coefficients).norm ();
  p.mahalanobis = mahalanobisDistanceOfCoefficients (p.coefficients, p.residual);
  return (p);
}

//////////////////////////////////////////////////////////////////////////////////////////////
SubspaceModel::Projection
SubspaceModel::projectPartial (const Shape& shape) const
{
  Projection p;
  p.residual = p.mahalanobis = std::numeric_limits<double>::infinity ();
  if (empty () || shape.cols () != mean_.cols ())
    return (p);
  std::vector<Eigen::Index> observed;
  for (Eigen::Index j = 0; j < shape.cols (); ++j)
    if (shape.col (j).allFinite ())
      observed.push_back (j);
  if (observed.size () < 3)
    return (p);
  const Eigen::Index m = static_cast<Eigen::Index> (observed.size ());
  const int d = getDimension ();
  Shape y (3, m), b0 (3, m);
  Eigen::MatrixXd B (3 * m, d);
  for (Eigen::Index k = 0; k < m; ++k) {
    y.col (k) = shape.col (observed[k]);
    b0.col (k) = mean_.col (observed[k]);
    B.middleRows (3 * k, 3) = basis_.middleRows (3 * observed[k], 3);
  }
  const double sigma2 = getEffectiveSigma () * getEffectiveSigma ();
  Eigen::MatrixXd normal = B.transpose () * B;
  for (int i = 0; i < d; ++i)
    normal (i, i) += sigma2 / std::max (eigenvalues_[i], 1e-300);
  const Eigen::LDLT<Eigen::MatrixXd> solver (normal);
  const double tol = 1e-9 * std::max (asVector (mean_).norm (), 1e-300);
  Eigen::VectorXd beta = Eigen::VectorXd::Zero (d);
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity ();
  for (int round = 0; round < 50; ++round) {
    Shape model = b0;
    if (d > 0) {
      const Eigen::VectorXd offset = B * beta;
      model += Eigen::Map<const Shape> (offset.data (), 3, m);
    }
    T = estimateRigidTransform (model, y);
    if (d == 0)
      break;
    const Eigen::Matrix3d r = T.topLeftCorner<3, 3> ();
    const Eigen::Vector3d t = T.topRightCorner<3, 1> ();
    const Shape aligned = r.transpose () * (y.colwise () - t);
    const Eigen::VectorXd next = solver.solve (B.transpose () * (asVector (aligned) - asVector (b0)));
    const double change = (next - beta).norm ();
    beta = next;
    if (change < tol)
      break;
  }
  p.transformation = T;
  p.coefficients = beta;
  const Shape fitted = reconstruct (beta, T);
  double sum = 0.0;
  for (Eigen::Index k = 0; k < m; ++k)
    sum += (fitted.col (observed[k]) - y.col (k)).squaredNorm ();
  p.residual = std::sqrt (sum / static_cast<double> (m));
  p.mahalanobis = mahalanobisDistanceOfCoefficients (beta);
  return (p);
}

//////////////////////////////////////////////////////////////////////////////////////////////
double
SubspaceModel::mahalanobisDistance (const Shape& shape) const
{
  return (project (shape).mahalanobis);
}

//////////////////////////////////////////////////////////////////////////////////////////////
double
SubspaceModel::mahalanobisDistanceAligned (const Shape& shape) const
{
  if (empty () || shape.cols () != mean_.cols ())
    return (std::numeric_limits<double>::infinity ());
  const Eigen::VectorXd delta = asVector (shape) - asVector (mean_);
  const Eigen::VectorXd beta = basis_.transpose () * delta;
  return (mahalanobisDistanceOfCoefficients (beta, (delta - basis_ * beta).norm ()));
}

//////////////////////////////////////////////////////////////////////////////////////////////
double
SubspaceModel::mahalanobisDistanceOfCoefficients (const Eigen::VectorXd& coefficients, double residual_norm) const
{
  if (empty () || coefficients.size () != eigenvalues_.size ())
    return (std::numeric_limits<double>::infinity ());
  const double sigma = getEffectiveSigma ();
  const double s2 = sigma * sigma;
  // A term x²/v with v = 0 is 0 for x = 0 and +inf otherwise (only when σ = 0).
  const auto term = [] (double x, double v) {
    if (v > 0.0)
      return (x * x / v);
    return (x == 0.0 ? 0.0 : std::numeric_limits<double>::infinity ());
  };
  double d2 = term (residual_norm, s2);
  for (Eigen::Index k = 0; k < coefficients.size (); ++k)
    d2 += term (coefficients[k], eigenvalues_[k] + s2);
  return (std::sqrt (d2));
}

} // namespace pcl_subsym
