/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Tests of SubspaceModel (Berner et al. 2011, Eq. 1): exact recovery of a generated
 * affine shape space under random rigid motions, Gram == covariance PCA, Mahalanobis
 * distances (in-space, mirrored, out-of-space of known size), invariants.
 *
 * Ground truth: a random mean shape m (n points) and a random orthonormal basis B of
 * dimension d in R^{3n}, generated orthogonal to the six infinitesimal rigid motions of
 * m (translations e_a ⊗ 1 and rotations e_a × m_j). Variation along a rigid direction
 * would be absorbed by the Procrustes alignment (it IS a rigid motion to first order),
 * so only the orthogonal part is recoverable as shape variation. The example
 * coefficients are centred to zero mean, which makes m exactly the Procrustes mean (up to
 * noise) and the optimal rotation of every example onto it exactly the true one: the
 * cross-covariance Σ_j m_j (m_j + δ_j)ᵀ is symmetric positive definite when δ is
 * orthogonal to the infinitesimal rotations of m.
 */
#include <pcl_subsym/subspace/subspace_model.h>

#include "analytic_shapes.h"

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/QR>
#include <Eigen/SVD>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace
{

using pcl_subsym::SubspaceModel;
using pcl_subsym::test::randomRotation;
using pcl_subsym::test::Rng;
using Shape = SubspaceModel::Shape;

constexpr double kRadToDeg = 180.0 / pcl_subsym::test::kPi;

Eigen::Matrix4d
makeTransform (const Eigen::Matrix3d& r, const Eigen::Vector3d& t)
{
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity ();
  m.topLeftCorner<3, 3> () = r;
  m.topRightCorner<3, 1> () = t;
  return (m);
}

Shape
apply (const Eigen::Matrix4d& t, const Shape& s)
{
  return ((t.topLeftCorner<3, 3> () * s).colwise () + t.topRightCorner<3, 1> ());
}

Eigen::VectorXd
vec (const Shape& s)
{
  return (Eigen::Map<const Eigen::VectorXd> (s.data (), s.size ()));
}

Shape
unvec (const Eigen::VectorXd& v)
{
  return (Eigen::Map<const Shape> (v.data (), 3, v.size () / 3));
}

/** Orthonormal basis of the column span (thin Q of a Householder QR). */
Eigen::MatrixXd
orthonormalize (const Eigen::MatrixXd& a)
{
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr (a);
  return (qr.householderQ () * Eigen::MatrixXd::Identity (a.rows (), a.cols ()));
}

/** The 3n×6 infinitesimal rigid motions of a shape: translations, rotations e_a × m_j. */
Eigen::MatrixXd
rigidDirections (const Shape& m)
{
  const Eigen::Index n = m.cols ();
  Eigen::MatrixXd r = Eigen::MatrixXd::Zero (3 * n, 6);
  for (Eigen::Index j = 0; j < n; ++j)
    for (int a = 0; a < 3; ++a) {
      r.block<3, 1> (3 * j, a) = Eigen::Vector3d::Unit (a);
      r.block<3, 1> (3 * j, 3 + a) = Eigen::Vector3d::Unit (a).cross (Eigen::Vector3d (m.col (j)));
    }
  return (r);
}

/** d random orthonormal vectors of R^{dim} orthogonal to the columns of `avoid`. */
Eigen::MatrixXd
randomOrthonormalComplement (Rng& rng, Eigen::Index dim, Eigen::Index d, const Eigen::MatrixXd& avoid)
{
  const Eigen::MatrixXd qa = orthonormalize (avoid);
  Eigen::MatrixXd g (dim, d);
  for (Eigen::Index i = 0; i < dim; ++i)
    for (Eigen::Index k = 0; k < d; ++k)
      g (i, k) = rng.gaussian ();
  g -= qa * (qa.transpose () * g);
  return (orthonormalize (g));
}

/** Principal angles (degrees) between the spans of two orthonormal bases. */
Eigen::VectorXd
principalAnglesDeg (const Eigen::MatrixXd& a, const Eigen::MatrixXd& b)
{
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd (a.transpose () * b);
  Eigen::VectorXd angles = svd.singularValues ();
  for (Eigen::Index i = 0; i < angles.size (); ++i)
    angles[i] = std::acos (std::min (1.0, angles[i])) * kRadToDeg;
  return (angles);
}

double
det3 (const Eigen::Matrix4d& t)
{
  return (t.topLeftCorner<3, 3> ().determinant ());
}

double
rotationAngleDeg (const Eigen::Matrix3d& a, const Eigen::Matrix3d& b)
{
  // atan2 of the antisymmetric and symmetric parts: accurate for small angles too.
  const Eigen::Matrix3d r = a * b.transpose ();
  const Eigen::Vector3d w (r (2, 1) - r (1, 2), r (0, 2) - r (2, 0), r (1, 0) - r (0, 1));
  return (std::atan2 (0.5 * w.norm (), 0.5 * (r.trace () - 1.0)) * kRadToDeg);
}

/** The generated ground truth. */
struct Synthetic
{
  Eigen::Index n = 120;
  Eigen::Index d = 2;
  std::size_t k = 30;
  double noise = 1e-4;
  Eigen::Vector2d stddev{2.0, 1.2};
  Shape mean;                   // m, centred
  Eigen::MatrixXd basis;        // B_true, 3n×d
  Eigen::MatrixXd coefficients; // d×k, zero mean
  SubspaceModel::TransformList transforms;
  SubspaceModel::ShapeList shapes;

  explicit Synthetic (std::uint64_t seed, std::size_t nr_examples = 30, Eigen::Index nr_points = 120)
    : n (nr_points), k (nr_examples)
  {
    Rng rng (seed);
    mean.resize (3, n);
    for (Eigen::Index j = 0; j < n; ++j)
      mean.col (j) << 1.0 * rng.gaussian (), 0.6 * rng.gaussian (), 0.3 * rng.gaussian ();
    mean = mean.colwise () - Eigen::Vector3d (mean.rowwise ().mean ());
    basis = randomOrthonormalComplement (rng, 3 * n, d, rigidDirections (mean));
    coefficients.resize (d, static_cast<Eigen::Index> (k));
    for (std::size_t i = 0; i < k; ++i)
      for (Eigen::Index c = 0; c < d; ++c)
        coefficients (c, static_cast<Eigen::Index> (i)) = stddev[c] * rng.gaussian ();
    coefficients = coefficients.colwise () - Eigen::VectorXd (coefficients.rowwise ().mean ());
    for (std::size_t i = 0; i < k; ++i) {
      const Eigen::Vector3d t (10.0 * rng.uniform () - 5.0, 10.0 * rng.uniform () - 5.0, 10.0 * rng.uniform () - 5.0);
      transforms.push_back (makeTransform (randomRotation (rng), t));
      shapes.push_back (makeShape (coefficients.col (static_cast<Eigen::Index> (i)), transforms.back (), rng));
    }
  }

  /** T (m + B λ) + noise. */
  Shape
  makeShape (const Eigen::VectorXd& lambda, const Eigen::Matrix4d& t, Rng& rng) const
  {
    Shape s = apply (t, unvec (vec (mean) + basis * lambda));
    for (Eigen::Index j = 0; j < s.size (); ++j)
      s.data ()[j] += noise * rng.gaussian ();
    return (s);
  }
};

/** Γ: the rigid map from the true model frame to the found one, from example 0. */
Eigen::Matrix4d
gauge (const SubspaceModel& model, const Synthetic& truth)
{
  return (model.getExampleTransforms ()[0].inverse () * truth.transforms[0]);
}

/** The found basis mapped back into the true model frame: (I ⊗ Γ_Rᵀ) B. */
Eigen::MatrixXd
basisInTrueFrame (const SubspaceModel& model, const Eigen::Matrix4d& g)
{
  const Eigen::Matrix3d rt = g.topLeftCorner<3, 3> ().transpose ();
  Eigen::MatrixXd b = model.getBasis ();
  for (Eigen::Index j = 0; j < b.rows () / 3; ++j)
    b.middleRows (3 * j, 3) = rt * b.middleRows (3 * j, 3);
  return (b);
}

/** The same shapes through the Gram, the covariance and the automatic PCA path. */
struct PcaPaths
{
  SubspaceModel gram, covariance, automatic;

  void
  build (const SubspaceModel::ShapeList& shapes)
  {
    gram.setPcaMethod (SubspaceModel::PcaMethod::Gram);
    covariance.setPcaMethod (SubspaceModel::PcaMethod::Covariance);
    ASSERT_TRUE (gram.build (shapes));
    ASSERT_TRUE (covariance.build (shapes));
    ASSERT_TRUE (automatic.build (shapes));
  }
};

} // namespace

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceModel, EstimateRigidTransformIsExactAndProper)
{
  Rng rng (7);
  Shape a (3, 20);
  for (Eigen::Index j = 0; j < a.size (); ++j)
    a.data ()[j] = rng.gaussian ();
  const Eigen::Matrix4d t = makeTransform (randomRotation (rng), Eigen::Vector3d (1.0, -2.0, 3.0));
  const Eigen::Matrix4d found = pcl_subsym::estimateRigidTransform (a, apply (t, a));
  EXPECT_LT ((found - t).cwiseAbs ().maxCoeff (), 1e-12);

  // A mirrored copy: the best orthogonal map would be a reflection; we get a rotation.
  Shape mirrored = a;
  mirrored.row (0) = -mirrored.row (0);
  const Eigen::Matrix4d m = pcl_subsym::estimateRigidTransform (a, apply (t, mirrored));
  EXPECT_NEAR (det3 (m), 1.0, 1e-12);
  EXPECT_GT ((apply (m, a) - apply (t, mirrored)).norm (), 0.1 * a.norm ());
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceModel, RecoversDimensionSpanTransformsAndCoefficients)
{
  const Synthetic truth (42);
  SubspaceModel model;
  ASSERT_TRUE (model.build (truth.shapes));
  ASSERT_EQ (model.getNumberOfPoints (), static_cast<std::size_t> (truth.n));
  ASSERT_EQ (model.getNumberOfExamples (), truth.k);
  EXPECT_EQ (model.getDimension (), 2);
  EXPECT_EQ (model.getAllEigenvalues ().size (), static_cast<Eigen::Index> (truth.k));
  EXPECT_LT (model.getProcrustesIterations (), model.getMaxProcrustesIterations ());

  // Mean centred, basis orthonormal.
  EXPECT_LT (model.getMean ().rowwise ().mean ().norm (), 1e-12);
  EXPECT_LT (
      (model.getBasis ().transpose () * model.getBasis () - Eigen::Matrix2d::Identity ()).cwiseAbs ().maxCoeff (),
      1e-12);

  // Eigenvalues = the eigenvalues of the coefficients' sample covariance.
  const Eigen::Matrix2d cov = truth.coefficients * truth.coefficients.transpose () / static_cast<double> (truth.k - 1);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es (cov);
  EXPECT_NEAR (model.getEigenvalues ()[0], es.eigenvalues ()[1], 1e-3 * es.eigenvalues ()[1]);
  EXPECT_NEAR (model.getEigenvalues ()[1], es.eigenvalues ()[0], 1e-3 * es.eigenvalues ()[0]);
  // The discarded modes are noise: below 1e-6 of the largest.
  EXPECT_LT (model.getAllEigenvalues ()[2], 1e-6 * model.getAllEigenvalues ()[0]);

  // Transforms: Tf_i Γ = Tt_i for all i, with Γ from example 0.
  const Eigen::Matrix4d g = gauge (model, truth);
  double max_rot = 0.0, max_trans = 0.0;
  for (std::size_t i = 0; i < truth.k; ++i) {
    const Eigen::Matrix4d ti = model.getExampleTransforms ()[i] * g;
    max_rot =
        std::max (max_rot, rotationAngleDeg (ti.topLeftCorner<3, 3> (), truth.transforms[i].topLeftCorner<3, 3> ()));
    max_trans =
        std::max (max_trans, (ti.topRightCorner<3, 1> () - truth.transforms[i].topRightCorner<3, 1> ()).norm ());
    EXPECT_NEAR (det3 (model.getExampleTransforms ()[i]), 1.0, 1e-12);
  }
  ::testing::Test::RecordProperty ("max_rotation_error_deg", std::to_string (max_rot));
  ::testing::Test::RecordProperty ("max_translation_error", std::to_string (max_trans));
  EXPECT_LT (max_rot, 0.01);
  EXPECT_LT (max_trans, 1e-3);
  // Gauge: T_1 is (nearly) a pure translation, the mean oriented like example 0.
  EXPECT_LT (rotationAngleDeg (model.getExampleTransforms ()[0].topLeftCorner<3, 3> (), Eigen::Matrix3d::Identity ()),
             0.01);

  // Mean: Γ m = b0.
  EXPECT_LT ((apply (g, truth.mean) - model.getMean ()).cwiseAbs ().maxCoeff (), 1e-3);

  // Span: principal angles between B_true and the found basis (in the true frame).
  const Eigen::MatrixXd found = basisInTrueFrame (model, g);
  const Eigen::VectorXd angles = principalAnglesDeg (truth.basis, found);
  ::testing::Test::RecordProperty ("max_principal_angle_deg", std::to_string (angles.maxCoeff ()));
  EXPECT_LT (angles.maxCoeff (), 1.0);
  EXPECT_LT (angles.maxCoeff (), 0.05); // what the noise level 1e-4 actually allows

  // Coefficients, compared through the variations they describe (sign/rotation free) and
  // through the reconstructions of the examples.
  double max_variation_err = 0.0, max_recon_err = 0.0;
  for (std::size_t i = 0; i < truth.k; ++i) {
    const Eigen::Index ii = static_cast<Eigen::Index> (i);
    const Eigen::VectorXd true_var = truth.basis * truth.coefficients.col (ii);
    const Eigen::VectorXd found_var = found * model.getExampleCoefficients ().col (ii);
    max_variation_err = std::max (max_variation_err, (true_var - found_var).norm () / true_var.norm ());
    const Shape recon = model.reconstruct (model.getExampleCoefficients ().col (ii), model.getExampleTransforms ()[i]);
    max_recon_err = std::max (max_recon_err, (recon - truth.shapes[i]).colwise ().norm ().maxCoeff ());
  }
  ::testing::Test::RecordProperty ("max_relative_variation_error", std::to_string (max_variation_err));
  ::testing::Test::RecordProperty ("max_reconstruction_error", std::to_string (max_recon_err));
  EXPECT_LT (max_variation_err, 2e-3);
  EXPECT_LT (max_recon_err, 2e-3);
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceModel, GramPathEqualsCovariancePath)
{
  const Synthetic truth (5);
  PcaPaths paths;
  ASSERT_NO_FATAL_FAILURE (paths.build (truth.shapes));
  const SubspaceModel &gram = paths.gram, &covariance = paths.covariance, &automatic = paths.automatic;
  ASSERT_EQ (gram.getDimension (), covariance.getDimension ());
  ASSERT_EQ (gram.getDimension (), 2);
  const double scale = gram.getAllEigenvalues ()[0];
  EXPECT_LT ((gram.getAllEigenvalues () - covariance.getAllEigenvalues ()).cwiseAbs ().maxCoeff (), 1e-10 * scale);
  EXPECT_LT ((gram.getBasis () - covariance.getBasis ()).cwiseAbs ().maxCoeff (), 1e-8);
  EXPECT_LT ((gram.getExampleCoefficients () - covariance.getExampleCoefficients ()).cwiseAbs ().maxCoeff (), 1e-8);
  EXPECT_EQ ((gram.getMean () - covariance.getMean ()).cwiseAbs ().maxCoeff (), 0.0);
  EXPECT_EQ ((gram.getBasis () - automatic.getBasis ()).cwiseAbs ().maxCoeff (), 0.0); // k < 3n: Gram

  // More examples than coordinates (k > 3n): automatic takes the covariance path.
  const Synthetic wide (6, 40, 10);
  PcaPaths wide_paths;
  ASSERT_NO_FATAL_FAILURE (wide_paths.build (wide.shapes));
  const SubspaceModel &g2 = wide_paths.gram, &c2 = wide_paths.covariance, &a2 = wide_paths.automatic;
  ASSERT_EQ (g2.getDimension (), 2);
  ASSERT_EQ (c2.getDimension (), 2);
  EXPECT_EQ (g2.getAllEigenvalues ().size (), 30); // min(k, 3n)
  EXPECT_LT ((g2.getAllEigenvalues () - c2.getAllEigenvalues ()).cwiseAbs ().maxCoeff (),
             1e-10 * g2.getAllEigenvalues ()[0]);
  EXPECT_LT ((g2.getBasis () - c2.getBasis ()).cwiseAbs ().maxCoeff (), 1e-8);
  EXPECT_EQ ((c2.getBasis () - a2.getBasis ()).cwiseAbs ().maxCoeff (), 0.0);
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceModel, MahalanobisInSpaceMirroredAndOutOfSpace)
{
  const Synthetic truth (11);
  SubspaceModel model;
  model.setSigma (0.05);
  ASSERT_TRUE (model.build (truth.shapes));
  ASSERT_EQ (model.getDimension (), 2);
  EXPECT_EQ (model.getEffectiveSigma (), 0.05);

  Rng rng (99);
  // A new shape of the space, in a new pose.
  const Eigen::Vector2d lambda (truth.stddev[0] * rng.gaussian (), truth.stddev[1] * rng.gaussian ());
  const Eigen::Matrix4d pose = makeTransform (randomRotation (rng), Eigen::Vector3d (3.0, -1.0, 2.0));
  const Shape in_space = truth.makeShape (lambda, pose, rng);
  const SubspaceModel::Projection p = model.project (in_space);
  ::testing::Test::RecordProperty ("in_space_mahalanobis", std::to_string (p.mahalanobis));
  EXPECT_LT (p.mahalanobis, 3.0);
  EXPECT_LT ((model.reconstruct (p.coefficients, p.transformation) - in_space).colwise ().norm ().maxCoeff (), 2e-3);
  // The transform: T Γ = pose.
  const Eigen::Matrix4d tg = p.transformation * gauge (model, truth);
  EXPECT_LT (rotationAngleDeg (tg.topLeftCorner<3, 3> (), pose.topLeftCorner<3, 3> ()), 0.01);
  EXPECT_LT ((tg.topRightCorner<3, 1> () - pose.topRightCorner<3, 1> ()).norm (), 1e-3);
  // Same variation as the truth (through the found basis in the true frame).
  const Eigen::VectorXd true_var = truth.basis * lambda;
  EXPECT_LT ((basisInTrueFrame (model, gauge (model, truth)) * p.coefficients - true_var).norm (),
             2e-3 * true_var.norm ());

  // Its mirror image (x → −x in the scene): no proper rotation aligns it.
  Shape mirrored = in_space;
  mirrored.row (0) = -mirrored.row (0);
  const SubspaceModel::Projection pm = model.project (mirrored);
  EXPECT_NEAR (det3 (pm.transformation), 1.0, 1e-12);
  ::testing::Test::RecordProperty ("mirrored_mahalanobis", std::to_string (pm.mahalanobis));
  EXPECT_GT (pm.mahalanobis, 50.0);
  EXPECT_GT (pm.residual, 1.0);

  // An out-of-space perturbation of norm s (orthogonal to the span and to the rigid
  // motions of the mean) of the mean shape: D ≈ s/σ.
  Eigen::MatrixXd avoid (3 * truth.n, 8);
  avoid << rigidDirections (truth.mean), truth.basis;
  const Eigen::VectorXd dir = randomOrthonormalComplement (rng, 3 * truth.n, 1, avoid).col (0);
  for (const double s : {0.2, 0.5, 1.0}) {
    Shape perturbed = apply (pose, unvec (vec (truth.mean) + s * dir));
    const SubspaceModel::Projection po = model.project (perturbed);
    EXPECT_NEAR (po.residual, s, 0.01 * s) << "s = " << s;
    ::testing::Test::RecordProperty ("out_of_space_mahalanobis_s" + std::to_string (s),
                                     std::to_string (po.mahalanobis));
    EXPECT_NEAR (po.mahalanobis, s / 0.05, 0.02 * s / 0.05) << "s = " << s;
  }
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceModel, MahalanobisMatchesDenseFormula)
{
  // D² = δᵀ (B Λ Bᵀ + σ² I)⁻¹ δ, brute force.
  const Synthetic truth (3, 12, 15);
  SubspaceModel model;
  ASSERT_TRUE (model.build (truth.shapes));
  ASSERT_EQ (model.getDimension (), 2);
  const Eigen::Index dim = 3 * truth.n;
  const double s2 = std::pow (model.getEffectiveSigma (), 2);
  const Eigen::MatrixXd cov =
      model.getBasis () * model.getEigenvalues ().asDiagonal () * model.getBasis ().transpose () +
      s2 * Eigen::MatrixXd::Identity (dim, dim);
  Rng rng (8);
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::VectorXd delta (dim);
    for (Eigen::Index i = 0; i < dim; ++i)
      delta[i] = 0.1 * rng.gaussian ();
    delta += model.getBasis () * Eigen::Vector2d (rng.gaussian (), rng.gaussian ());
    const double dense = std::sqrt (delta.dot (cov.ldlt ().solve (delta)));
    const Shape y = unvec (model.getMeanVector () + delta);
    EXPECT_NEAR (model.mahalanobisDistanceAligned (y), dense, 1e-9 * dense);
  }
  // Coefficients alone.
  const Eigen::Vector2d beta (1.0, -2.0);
  EXPECT_NEAR (model.mahalanobisDistanceOfCoefficients (beta),
               std::sqrt (1.0 / (model.getEigenvalues ()[0] + s2) + 4.0 / (model.getEigenvalues ()[1] + s2)), 1e-12);
  EXPECT_TRUE (std::isinf (model.mahalanobisDistanceOfCoefficients (Eigen::Vector3d::Zero ())));
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceModel, MirroredExampleIsShapeVariation)
{
  Synthetic truth (21);
  SubspaceModel plain;
  ASSERT_TRUE (plain.build (truth.shapes));
  ASSERT_EQ (plain.getDimension (), 2);
  // Add a mirrored copy of example 3: aligned by a proper rotation only, it brings its
  // mirror difference as a new dominant mode.
  Shape mirrored = truth.shapes[3];
  mirrored.row (1) = -mirrored.row (1);
  truth.shapes.push_back (mirrored);
  SubspaceModel with_mirror;
  ASSERT_TRUE (with_mirror.build (truth.shapes));
  EXPECT_NEAR (det3 (with_mirror.getExampleTransforms ().back ()), 1.0, 1e-12);
  EXPECT_GE (with_mirror.getDimension (), 3);
  // The mirrored example is the one far from the others in the model's own metric.
  const double d_mirror =
      with_mirror.mahalanobisDistanceOfCoefficients (with_mirror.getExampleCoefficients ().col (30));
  const double d_other = with_mirror.mahalanobisDistanceOfCoefficients (with_mirror.getExampleCoefficients ().col (3));
  EXPECT_GT (d_mirror, 3.0);
  EXPECT_GT (d_mirror, 2.0 * d_other);
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceModel, ThresholdAndDimensionCap)
{
  const Synthetic truth (42); // eigenvalue ratio about (1.2/2)² = 0.36
  SubspaceModel model;
  model.setRelativeEigenvalueThreshold (0.6);
  ASSERT_TRUE (model.build (truth.shapes));
  EXPECT_EQ (model.getDimension (), 1);
  model.setRelativeEigenvalueThreshold (0.1);
  model.setMaxDimension (1);
  ASSERT_TRUE (model.build (truth.shapes));
  EXPECT_EQ (model.getDimension (), 1);
  model.setMaxDimension (0);
  ASSERT_TRUE (model.build (truth.shapes));
  EXPECT_EQ (model.getDimension (), 0);
  EXPECT_EQ (model.project (truth.shapes[2]).coefficients.size (), 0);
  // Threshold 0: every numerically non-zero mode; the noise fills the k − 1 dimensions.
  model.setMaxDimension (-1);
  model.setRelativeEigenvalueThreshold (0.0);
  ASSERT_TRUE (model.build (truth.shapes));
  EXPECT_EQ (model.getDimension (), static_cast<int> (truth.k) - 1);

  // Noise-free: threshold 0 keeps exactly the true dimension.
  Synthetic clean (42);
  clean.noise = 0.0;
  SubspaceModel::ShapeList shapes;
  Rng rng (1);
  for (std::size_t i = 0; i < clean.k; ++i)
    shapes.push_back (
        clean.makeShape (clean.coefficients.col (static_cast<Eigen::Index> (i)), clean.transforms[i], rng));
  ASSERT_TRUE (model.build (shapes));
  EXPECT_EQ (model.getDimension (), 2);

  // Identical examples: no variation at all.
  ASSERT_TRUE (model.build (SubspaceModel::ShapeList (4, clean.mean)));
  EXPECT_EQ (model.getDimension (), 0);
  EXPECT_NEAR (model.mahalanobisDistance (clean.mean), 0.0, 1e-9);
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceModel, InvariantUnderUnitsAndGlobalMotion)
{
  const Synthetic truth (13);
  SubspaceModel model;
  ASSERT_TRUE (model.build (truth.shapes));
  Rng rng (4);
  const Shape query =
      truth.makeShape (Eigen::Vector2d (1.0, 0.5), makeTransform (randomRotation (rng), Eigen::Vector3d::Ones ()), rng);
  const double d = model.mahalanobisDistance (query);

  // Millimetres instead of metres: eigenvalues × 1e6, same basis, same distances (σ is
  // relative by default).
  SubspaceModel::ShapeList scaled;
  for (const auto& s : truth.shapes)
    scaled.push_back (1000.0 * s);
  SubspaceModel mm;
  ASSERT_TRUE (mm.build (scaled));
  ASSERT_EQ (mm.getDimension (), model.getDimension ());
  EXPECT_LT ((mm.getEigenvalues () / 1e6 - model.getEigenvalues ()).cwiseAbs ().maxCoeff (),
             1e-9 * model.getEigenvalues ()[0]);
  EXPECT_LT ((mm.getBasis () - model.getBasis ()).cwiseAbs ().maxCoeff (), 1e-9);
  EXPECT_NEAR (mm.mahalanobisDistance (1000.0 * query), d, 1e-9 * d);

  // Moving the whole scene rigidly changes nothing but the transforms.
  const Eigen::Matrix4d global = makeTransform (randomRotation (rng), Eigen::Vector3d (-7.0, 2.0, 1.0));
  SubspaceModel::ShapeList moved;
  for (const auto& s : truth.shapes)
    moved.push_back (apply (global, s));
  SubspaceModel mv;
  ASSERT_TRUE (mv.build (moved));
  EXPECT_LT ((mv.getEigenvalues () - model.getEigenvalues ()).cwiseAbs ().maxCoeff (),
             1e-9 * model.getEigenvalues ()[0]);
  EXPECT_NEAR (mv.mahalanobisDistance (apply (global, query)), d, 1e-8 * d);
  // The model frame follows the first example (the gauge), so compare what is
  // gauge-free: the placed reconstructions and the relative transforms T_i T_0⁻¹.
  const auto& t = model.getExampleTransforms ();
  const auto& tm = mv.getExampleTransforms ();
  for (std::size_t i = 0; i < truth.k; ++i) {
    const Eigen::Index ii = static_cast<Eigen::Index> (i);
    const Shape a = mv.reconstruct (mv.getExampleCoefficients ().col (ii), tm[i]);
    const Shape b = apply (global, model.reconstruct (model.getExampleCoefficients ().col (ii), t[i]));
    EXPECT_LT ((a - b).cwiseAbs ().maxCoeff (), 1e-8);
    EXPECT_LT ((tm[i] * tm[0].inverse () - global * t[i] * t[0].inverse () * global.inverse ()).cwiseAbs ().maxCoeff (),
               1e-8);
  }
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceModel, ProjectReconstructRoundTrip)
{
  const Synthetic truth (17);
  SubspaceModel model;
  ASSERT_TRUE (model.build (truth.shapes));
  const Eigen::Vector2d beta (0.7, -1.3);
  Rng rng (2);
  const Eigen::Matrix4d t = makeTransform (randomRotation (rng), Eigen::Vector3d (0.5, 4.0, -2.0));
  const Shape y = model.reconstruct (beta, t);
  const SubspaceModel::Projection p = model.project (y);
  EXPECT_LT ((p.coefficients - beta).cwiseAbs ().maxCoeff (), 1e-9);
  EXPECT_LT ((p.transformation - t).cwiseAbs ().maxCoeff (), 1e-9);
  EXPECT_LT (p.residual, 1e-9);
  EXPECT_NEAR (p.mahalanobis, model.mahalanobisDistanceOfCoefficients (beta), 1e-9);
  EXPECT_LT ((model.projectAligned (model.reconstruct (beta)) - beta).cwiseAbs ().maxCoeff (), 1e-12);
  EXPECT_EQ ((model.reconstruct (Eigen::VectorXd ()) - model.getMean ()).cwiseAbs ().maxCoeff (), 0.0);
  EXPECT_EQ ((vec (model.getMode (1)) - model.getBasis ().col (1)).cwiseAbs ().maxCoeff (), 0.0);
  EXPECT_EQ (model.reconstruct (Eigen::Vector3d::Zero ()).cols (), 0);
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceModel, BuildFromCloudsAndVectors)
{
  const Synthetic truth (9);
  SubspaceModel reference;
  ASSERT_TRUE (reference.build (truth.shapes));

  std::vector<pcl::PointCloud<pcl::PointXYZ>> clouds (truth.k);
  std::vector<pcl::PointCloud<pcl::PointXYZ>::ConstPtr> pointers;
  Eigen::MatrixXd vectors (3 * truth.n, static_cast<Eigen::Index> (truth.k));
  for (std::size_t i = 0; i < truth.k; ++i) {
    for (Eigen::Index j = 0; j < truth.n; ++j) {
      const Eigen::Vector3d p = truth.shapes[i].col (j);
      clouds[i].push_back (
          pcl::PointXYZ (static_cast<float> (p.x ()), static_cast<float> (p.y ()), static_cast<float> (p.z ())));
    }
    pointers.emplace_back (new pcl::PointCloud<pcl::PointXYZ> (clouds[i]));
    vectors.col (static_cast<Eigen::Index> (i)) = vec (truth.shapes[i]);
  }
  SubspaceModel from_clouds, from_pointers, from_vectors;
  ASSERT_TRUE (from_clouds.buildFromClouds (clouds));
  ASSERT_TRUE (from_pointers.buildFromClouds (pointers));
  ASSERT_TRUE (from_vectors.buildFromVectors (vectors));
  EXPECT_EQ ((from_vectors.getBasis () - reference.getBasis ()).cwiseAbs ().maxCoeff (), 0.0);
  ASSERT_EQ (from_clouds.getDimension (), 2);
  EXPECT_EQ ((from_clouds.getBasis () - from_pointers.getBasis ()).cwiseAbs ().maxCoeff (), 0.0);
  // float rounding of the coordinates (~1e-7 of 5) against noise 1e-4: same model.
  EXPECT_LT ((from_clouds.getEigenvalues () - reference.getEigenvalues ()).cwiseAbs ().maxCoeff (),
             1e-4 * reference.getEigenvalues ()[0]);
  EXPECT_LT ((from_clouds.getBasis () - reference.getBasis ()).cwiseAbs ().maxCoeff (), 1e-4);
  EXPECT_EQ (SubspaceModel::shapeFromCloud (clouds[0]).cols (), truth.n);
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceModel, RejectsBadInput)
{
  SubspaceModel model;
  EXPECT_FALSE (model.build (SubspaceModel::ShapeList ()));
  EXPECT_TRUE (model.empty ());
  EXPECT_FALSE (model.build (SubspaceModel::ShapeList (2, Shape (3, 0))));
  SubspaceModel::ShapeList mismatch{Shape::Random (3, 5), Shape::Random (3, 6)};
  EXPECT_FALSE (model.build (mismatch));
  SubspaceModel::ShapeList nan{Shape::Random (3, 5), Shape::Random (3, 5)};
  nan[1](2, 3) = std::numeric_limits<double>::quiet_NaN ();
  EXPECT_FALSE (model.build (nan));
  EXPECT_TRUE (model.empty ());
  EXPECT_FALSE (model.buildFromVectors (Eigen::MatrixXd::Zero (7, 3)));
  std::vector<pcl::PointCloud<pcl::PointXYZ>::ConstPtr> null_clouds (2);
  EXPECT_FALSE (model.buildFromClouds (null_clouds));
  model.setRelativeEigenvalueThreshold (1.5);
  EXPECT_FALSE (model.build (SubspaceModel::ShapeList (2, Shape::Random (3, 5))));
  model.setRelativeEigenvalueThreshold (0.1);
  for (const double bad : {-1.0, std::numeric_limits<double>::quiet_NaN ()}) {
    model.setRelativeSigmaFloor (bad);
    EXPECT_FALSE (model.build (SubspaceModel::ShapeList (2, Shape::Random (3, 5))));
    model.setRelativeSigmaFloor (0.01);
    model.setSigmaFloor (bad);
    EXPECT_FALSE (model.build (SubspaceModel::ShapeList (2, Shape::Random (3, 5))));
    model.setSigmaFloor (0.0);
  }

  // Queries on an empty model or with the wrong size.
  EXPECT_TRUE (std::isinf (model.mahalanobisDistance (Shape::Random (3, 5))));
  ASSERT_TRUE (
      model.build (SubspaceModel::ShapeList{Shape::Random (3, 5), Shape::Random (3, 5), Shape::Random (3, 5)}));
  EXPECT_TRUE (std::isinf (model.mahalanobisDistance (Shape::Random (3, 6))));
  EXPECT_EQ (model.projectAligned (Shape::Random (3, 4)).size (), 0);

  // setFromBasis: orthonormal basis required.
  EXPECT_FALSE (model.setFromBasis (Shape::Random (3, 4), Eigen::MatrixXd::Ones (12, 1), Eigen::VectorXd::Ones (1)));
  EXPECT_FALSE (model.setFromBasis (Shape::Random (3, 4), Eigen::MatrixXd::Zero (11, 0), Eigen::VectorXd ()));
  Eigen::MatrixXd b = Eigen::MatrixXd::Zero (12, 1);
  b (4, 0) = 1.0;
  EXPECT_FALSE (model.setFromBasis (Shape::Random (3, 4), b, -Eigen::VectorXd::Ones (1)));
  ASSERT_TRUE (model.setFromBasis (Shape::Random (3, 4), b, Eigen::VectorXd::Constant (1, 2.0)));
  EXPECT_EQ (model.getDimension (), 1);
  EXPECT_EQ (model.getNumberOfExamples (), 0u);
}
