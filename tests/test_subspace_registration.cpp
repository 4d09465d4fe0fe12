/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Tests of SubspaceRegistration (Berner et al. 2011, Eq. 2): fitting a model instance to
 * a densely sampled target with exact normals, from a 20° / 10 % off initial guess, with
 * and without far outliers, and the bookkeeping of the pcl::Registration interface.
 *
 * Ground truth: a continuous family of shapes x(s; β) over the unit sphere s ∈ S²,
 *   x(s; β) = base(s) + Σ_k c_k g'_k(s),  c = R_q⁻¹ β,
 * base = an asymmetric bumpy ellipsoid, g_k = a stretch and a bend, g'_k = g_k minus its
 * least-squares infinitesimal rigid motion (τ_k + ω_k × base(s)) on the model samples
 * (so no mode is a rigid motion and T is unique), and G' = Q R_q the QR factorisation of
 * the modes sampled at the n model points. The model is (b0 = base(s_j), B = Q), set with
 * SubspaceModel::setFromBasis; its instance at β is exactly the family member at β at
 * the samples s_j, so a dense target is the family member sampled at many s with
 * normals from the derivatives.
 */
#include <pcl_subsym/subspace/subspace_registration.h>

#include "analytic_shapes.h"

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <Eigen/Geometry>
#include <Eigen/QR>

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

namespace
{

using pcl_subsym::SubspaceFitResult;
using pcl_subsym::SubspaceModel;
using pcl_subsym::test::randomRotation;
using pcl_subsym::test::Rng;

constexpr double kPi = pcl_subsym::test::kPi;
constexpr double kRadToDeg = 180.0 / kPi;

Eigen::Vector3d
randomUnit (Rng& rng)
{
  return (Eigen::Vector3d (rng.gaussian (), rng.gaussian (), rng.gaussian ()).normalized ());
}

/** Fibonacci sphere point i of n. */
Eigen::Vector3d
fibonacci (std::size_t i, std::size_t n)
{
  const double golden = kPi * (3.0 - std::sqrt (5.0));
  const double z = 1.0 - 2.0 * (static_cast<double> (i) + 0.5) / static_cast<double> (n);
  const double r = std::sqrt (std::max (0.0, 1.0 - z * z));
  const double phi = golden * static_cast<double> (i);
  return (Eigen::Vector3d (r * std::cos (phi), r * std::sin (phi), z));
}

double
rotationErrorDeg (const Eigen::Matrix4f& a, const Eigen::Matrix4d& b)
{
  // atan2 of the antisymmetric and symmetric parts: accurate for small angles too.
  const Eigen::Matrix3d r = a.topLeftCorner<3, 3> ().cast<double> () * b.topLeftCorner<3, 3> ().transpose ();
  const Eigen::Vector3d w (r (2, 1) - r (1, 2), r (0, 2) - r (2, 0), r (1, 0) - r (0, 1));
  return (std::atan2 (0.5 * w.norm (), 0.5 * (r.trace () - 1.0)) * kRadToDeg);
}

/** The continuous shape family and its discrete model (see the file comment). */
struct Family
{
  std::size_t n;
  Eigen::Vector3d bump_a = Eigen::Vector3d (0.6, 0.5, 0.6).normalized ();
  Eigen::Vector3d bump_b = Eigen::Vector3d (-0.7, 0.2, -0.5).normalized ();
  std::vector<Eigen::Vector3d> samples; // s_j
  Eigen::Matrix<double, 6, 2> rigid;    // (τ_k, ω_k) per mode
  Eigen::Matrix2d rq;                   // G' = Q R_q
  Eigen::Matrix2d rq_inv;
  SubspaceModel::Ptr model;
  double size = 0.0;     // bounding-box diagonal of b0
  Eigen::Vector2d range; // coefficient range: ±3 sqrt(λ_k)

  explicit Family (std::size_t nr_points = 150) : n (nr_points), model (new SubspaceModel)
  {
    const Eigen::Index nn = static_cast<Eigen::Index> (n);
    SubspaceModel::Shape b0 (3, nn);
    Eigen::MatrixXd g (3 * nn, 2), rd = Eigen::MatrixXd::Zero (3 * nn, 6);
    for (std::size_t j = 0; j < n; ++j) {
      const Eigen::Index jj = static_cast<Eigen::Index> (j);
      samples.push_back (fibonacci (j, n));
      b0.col (jj) = base (samples[j]);
      for (int k = 0; k < 2; ++k)
        g.block<3, 1> (3 * jj, k) = rawMode (k, samples[j]);
      for (int a = 0; a < 3; ++a) {
        rd.block<3, 1> (3 * jj, a) = Eigen::Vector3d::Unit (a);
        rd.block<3, 1> (3 * jj, 3 + a) = Eigen::Vector3d::Unit (a).cross (Eigen::Vector3d (b0.col (jj)));
      }
    }
    rigid = (rd.transpose () * rd).ldlt ().solve (rd.transpose () * g);
    const Eigen::MatrixXd gp = g - rd * rigid;
    const Eigen::HouseholderQR<Eigen::MatrixXd> qr (gp);
    const Eigen::MatrixXd q = qr.householderQ () * Eigen::MatrixXd::Identity (3 * nn, 2);
    rq = q.transpose () * gp;
    rq_inv = rq.inverse ();
    // Prior: c ~ N(0, 0.5² I) → cov β = 0.25 R_q R_qᵀ; its diagonal as the variances.
    const Eigen::Vector2d lambda = (0.25 * rq * rq.transpose ()).diagonal ();
    range = 6.0 * lambda.cwiseSqrt ();
    EXPECT_TRUE (model->setFromBasis (b0, q, lambda));
    size = (b0.rowwise ().maxCoeff () - b0.rowwise ().minCoeff ()).norm ();
  }

  Eigen::Vector3d
  base (const Eigen::Vector3d& s) const
  {
    const double bump =
        0.15 * std::exp (-(s - bump_a).squaredNorm () / 0.25) - 0.08 * std::exp (-(s - bump_b).squaredNorm () / 0.15);
    return (Eigen::Vector3d (1.0 * s.x (), 0.7 * s.y (), 0.45 * s.z ()) + bump * s);
  }

  static Eigen::Vector3d
  rawMode (int k, const Eigen::Vector3d& s)
  {
    if (k == 0)
      return (Eigen::Vector3d (0.3 * s.x (), 0.0, 0.0));        // stretch along x
    return (Eigen::Vector3d (0.0, 0.0, 0.3 * s.x () * s.x ())); // bend: z grows with x²
  }

  /** g'_k(s) = g_k(s) − τ_k − ω_k × base(s). */
  Eigen::Vector3d
  mode (int k, const Eigen::Vector3d& s) const
  {
    const Eigen::Vector3d tau = rigid.col (k).head<3> ();
    const Eigen::Vector3d omega = rigid.col (k).tail<3> ();
    return (rawMode (k, s) - tau - omega.cross (base (s)));
  }

  /** x(s; β). */
  Eigen::Vector3d
  point (const Eigen::Vector3d& s, const Eigen::Vector2d& beta) const
  {
    const Eigen::Vector2d c = rq_inv * beta;
    return (base (s) + c[0] * mode (0, s) + c[1] * mode (1, s));
  }

  /** Outward unit normal of x(·; β) at s (central differences on the sphere). */
  Eigen::Vector3d
  normal (const Eigen::Vector3d& s, const Eigen::Vector2d& beta) const
  {
    const Eigen::Vector3d any = (std::abs (s.x ()) < 0.9) ? Eigen::Vector3d::UnitX () : Eigen::Vector3d::UnitY ();
    const Eigen::Vector3d u = s.cross (any).normalized ();
    const Eigen::Vector3d v = s.cross (u); // (u, v, s) right-handed: u × v = s
    const double h = 1e-5;
    const Eigen::Vector3d xu = point ((s + h * u).normalized (), beta) - point ((s - h * u).normalized (), beta);
    const Eigen::Vector3d xv = point ((s + h * v).normalized (), beta) - point ((s - h * v).normalized (), beta);
    return (xu.cross (xv).normalized ());
  }

  /** The family member at β, sampled at m sphere points, placed by t, with normals. */
  pcl::PointCloud<pcl::PointNormal>::Ptr
  target (const Eigen::Vector2d& beta, const Eigen::Matrix4d& t, std::size_t m, double min_sx = -2.0) const
  {
    pcl::PointCloud<pcl::PointNormal>::Ptr cloud (new pcl::PointCloud<pcl::PointNormal>);
    const Eigen::Matrix3d r = t.topLeftCorner<3, 3> ();
    for (std::size_t i = 0; i < m; ++i) {
      const Eigen::Vector3d s = fibonacci (i, m);
      if (s.x () < min_sx)
        continue;
      pcl::PointNormal p;
      p.getVector3fMap () = (r * point (s, beta) + t.topRightCorner<3, 1> ()).cast<float> ();
      p.getNormalVector3fMap () = (r * normal (s, beta)).cast<float> ();
      cloud->push_back (p);
    }
    return (cloud);
  }
};

/** A test scene: family, true (T, β), the 20° / 10 % off guess. */
struct Scene
{
  Family family;
  Eigen::Vector2d beta_true;
  Eigen::Matrix4d t_true = Eigen::Matrix4d::Identity ();
  Eigen::Matrix4f guess = Eigen::Matrix4f::Identity ();

  explicit Scene (std::uint64_t seed)
  {
    Rng rng (seed);
    beta_true = family.rq * Eigen::Vector2d (0.8, -0.6);
    t_true.topLeftCorner<3, 3> () = randomRotation (rng);
    t_true.topRightCorner<3, 1> () << 1.0, -2.0, 0.5;
    Eigen::Matrix4d delta = Eigen::Matrix4d::Identity ();
    delta.topLeftCorner<3, 3> () = Eigen::AngleAxisd (20.0 / kRadToDeg, randomUnit (rng)).toRotationMatrix ();
    delta.topRightCorner<3, 1> () = 0.1 * family.size * randomUnit (rng);
    guess = (t_true * delta).cast<float> ();
  }

  double
  rotationError (const Eigen::Matrix4f& t) const
  {
    return (rotationErrorDeg (t, t_true));
  }

  /** Translation error in fractions of the shape size. */
  double
  translationError (const Eigen::Matrix4f& t) const
  {
    return ((t.topRightCorner<3, 1> ().cast<double> () - t_true.topRightCorner<3, 1> ()).norm () / family.size);
  }

  /** Largest coefficient error in fractions of the coefficient range. */
  double
  coefficientError (const Eigen::VectorXf& beta) const
  {
    if (beta.size () != 2)
      return (std::numeric_limits<double>::infinity ());
    return ((beta.cast<double> () - beta_true).cwiseAbs ().cwiseQuotient (family.range).maxCoeff ());
  }
};

void
recordErrors (const std::string& prefix, const Scene& scene, const SubspaceFitResult& r)
{
  ::testing::Test::RecordProperty (prefix + "_rotation_deg", std::to_string (scene.rotationError (r.transformation)));
  ::testing::Test::RecordProperty (prefix + "_translation_rel",
                                   std::to_string (scene.translationError (r.transformation)));
  ::testing::Test::RecordProperty (prefix + "_coefficient_rel",
                                   std::to_string (scene.coefficientError (r.coefficients)));
  ::testing::Test::RecordProperty (prefix + "_iterations", std::to_string (r.iterations));
}

/** r (of the run called what) converged to the true pose and coefficients: within 0.5°,
  * 0.5 % of the size and 2 % of the coefficient range. */
void
expectRecovered (const std::string& what, const Scene& scene, const SubspaceFitResult& r)
{
  SCOPED_TRACE (what);
  EXPECT_TRUE (r.converged);
  EXPECT_LT (scene.rotationError (r.transformation), 0.5);
  EXPECT_LT (scene.translationError (r.transformation), 0.005);
  EXPECT_LT (scene.coefficientError (r.coefficients), 0.02);
}

using Registration = pcl_subsym::SubspaceRegistration<pcl::PointXYZ, pcl::PointNormal>;

} // namespace

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceRegistration, ConvergesFromRotatedTranslatedGuess)
{
  const Scene scene (1);
  const auto target = scene.family.target (scene.beta_true, scene.t_true, 20000);
  // Sanity: the initial guess is really 20° / 10 % off and β starts at 0.
  EXPECT_NEAR (scene.rotationError (scene.guess), 20.0, 1e-3);
  EXPECT_NEAR (scene.translationError (scene.guess), 0.1, 1e-6);

  Registration reg;
  reg.setModel (scene.family.model);
  reg.setInputTarget (target);
  pcl::PointCloud<pcl::PointXYZ> output;
  reg.align (output, scene.guess);
  const SubspaceFitResult& r = reg.getResult ();
  recordErrors ("point_to_plane", scene, r);

  EXPECT_TRUE (reg.hasConverged ());
  EXPECT_TRUE (r.converged);
  EXPECT_LT (r.iterations, reg.getMaximumIterations ());
  EXPECT_LT (scene.rotationError (reg.getFinalTransformation ()), 0.5);
  EXPECT_LT (scene.translationError (reg.getFinalTransformation ()), 0.005);
  EXPECT_LT (scene.coefficientError (reg.getFinalCoefficients ()), 0.02);
  // What the method actually achieves on this exact target (a regression margin).
  EXPECT_LT (scene.rotationError (r.transformation), 0.05);
  EXPECT_LT (scene.translationError (r.transformation), 5e-4);
  EXPECT_LT (scene.coefficientError (r.coefficients), 2e-3);

  // Bookkeeping: the result struct, the output cloud, fitness, Mahalanobis.
  EXPECT_EQ (r.transformation, reg.getFinalTransformation ());
  EXPECT_EQ (r.coefficients, reg.getFinalCoefficients ());
  EXPECT_EQ (r.fitness, 1.0); // no truncation: every model point has a correspondence
  EXPECT_EQ (reg.getCorrespondences ().size (), scene.family.n);
  const double spacing = std::sqrt (4.0 * kPi / 20000.0); // on the unit sphere; the shape is smaller
  EXPECT_LT (r.rmse, spacing);
  EXPECT_LT (reg.getFitnessScore (), spacing * spacing);
  EXPECT_NEAR (r.mahalanobis, scene.family.model->mahalanobisDistanceOfCoefficients (r.coefficients.cast<double> ()),
               1e-6);
  EXPECT_NEAR (r.mahalanobis, scene.family.model->mahalanobisDistanceOfCoefficients (scene.beta_true), 0.05);
  EXPECT_LT (r.observed_mahalanobis, 3.0);
  ASSERT_EQ (output.size (), scene.family.n);
  const SubspaceModel::Shape fitted =
      scene.family.model->reconstruct (r.coefficients.cast<double> (), r.transformation.cast<double> ());
  double max_err = 0.0, max_true_err = 0.0;
  for (std::size_t j = 0; j < output.size (); ++j) {
    const Eigen::Vector3d p = output[j].getVector3fMap ().cast<double> ();
    max_err = std::max (max_err, (p - fitted.col (static_cast<Eigen::Index> (j))).norm ());
    const Eigen::Vector3d truth =
        scene.t_true.topLeftCorner<3, 3> () * scene.family.point (scene.family.samples[j], scene.beta_true) +
        scene.t_true.topRightCorner<3, 1> ();
    max_true_err = std::max (max_true_err, (p - truth).norm ());
  }
  EXPECT_LT (max_err, 1e-5);
  EXPECT_LT (max_true_err, 0.005 * scene.family.size);
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceRegistration, TruncationRejectsFarOutliers)
{
  const Scene scene (2);
  auto target = scene.family.target (scene.beta_true, scene.t_true, 20000);
  const std::size_t nr_surface = target->size ();

  // 30 % far outliers: uniform in the bounding box grown by half the size, none closer than
  // 15 % of the size to the surface. Random normals.
  pcl::KdTreeFLANN<pcl::PointNormal> tree;
  tree.setInputCloud (target);
  Eigen::Vector3f lo = target->getMatrixXfMap ().topRows<3> ().rowwise ().minCoeff ();
  Eigen::Vector3f hi = target->getMatrixXfMap ().topRows<3> ().rowwise ().maxCoeff ();
  const float margin = static_cast<float> (0.5 * scene.family.size);
  lo.array () -= margin;
  hi.array () += margin;
  const double min_dist = 0.15 * scene.family.size;
  Rng rng (77);
  pcl::Indices nn (1);
  std::vector<float> d2 (1);
  std::vector<pcl::PointNormal> outliers;
  while (outliers.size () < (3 * nr_surface) / 10) {
    pcl::PointNormal p;
    for (int a = 0; a < 3; ++a)
      p.data[a] = lo[a] + static_cast<float> (rng.uniform ()) * (hi[a] - lo[a]);
    tree.nearestKSearch (p, 1, nn, d2);
    if (std::sqrt (d2[0]) < min_dist)
      continue;
    p.getNormalVector3fMap () = randomUnit (rng).cast<float> ();
    outliers.push_back (p);
  }
  for (const auto& p : outliers)
    target->push_back (p);

  Registration reg;
  reg.setModel (scene.family.model);
  reg.setInputTarget (target);
  reg.setMaxCorrespondenceDistance (0.1 * scene.family.size);
  pcl::PointCloud<pcl::PointXYZ> output;
  reg.align (output, scene.guess);
  const SubspaceFitResult& r = reg.getResult ();
  recordErrors ("outliers_truncated", scene, r);
  EXPECT_TRUE (reg.hasConverged ());
  EXPECT_LT (scene.rotationError (r.transformation), 0.5);
  EXPECT_LT (scene.translationError (r.transformation), 0.005);
  EXPECT_LT (scene.coefficientError (r.coefficients), 0.02);
  EXPECT_EQ (r.fitness, 1.0);
  for (const auto& c : reg.getCorrespondences ())
    EXPECT_LT (static_cast<std::size_t> (c.index_match), nr_surface); // never an outlier

  // Without truncation the same fit still succeeds here: on a complete, dense target the
  // surface is always nearer than points 15 % away. Truncation matters where the target
  // lacks a part of the model (a partial match): see MissingPartNeedsTruncation.
  Registration plain;
  plain.setModel (scene.family.model);
  plain.setInputTarget (target);
  plain.align (output, scene.guess);
  recordErrors ("outliers_untruncated", scene, plain.getResult ());
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceRegistration, MissingPartNeedsTruncation)
{
  // The target lacks the part s_x < −0.3 of the shape; all model points take part. Without
  // truncation the model points over the hole pull towards the hole's rim.
  const Scene scene (10);
  const auto target = scene.family.target (scene.beta_true, scene.t_true, 20000, -0.3);
  pcl::PointCloud<pcl::PointXYZ> output;
  Registration truncated;
  truncated.setModel (scene.family.model);
  truncated.setInputTarget (target);
  truncated.setMaxCorrespondenceDistance (0.05 * scene.family.size);
  truncated.align (output, scene.guess);
  const SubspaceFitResult& r = truncated.getResult ();
  recordErrors ("missing_part_truncated", scene, r);
  expectRecovered ("missing_part_truncated", scene, r);
  EXPECT_GT (r.fitness, 0.6); // the model points over the hole have no correspondence
  EXPECT_LT (r.fitness, 0.8);

  Registration plain;
  plain.setModel (scene.family.model);
  plain.setInputTarget (target);
  plain.align (output, scene.guess);
  recordErrors ("missing_part_untruncated", scene, plain.getResult ());
  EXPECT_EQ (plain.getResult ().fitness, 1.0);
  EXPECT_GT (scene.coefficientError (plain.getResult ().coefficients), 0.1);
  EXPECT_GT (scene.translationError (plain.getResult ().transformation), 0.02);
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceRegistration, ZeroIterationsIsNotConverged)
{
  const Scene scene (3);
  Registration reg;
  reg.setModel (scene.family.model);
  reg.setInputTarget (scene.family.target (scene.beta_true, scene.t_true, 5000));
  reg.setMaximumIterations (0);
  pcl::PointCloud<pcl::PointXYZ> output;
  reg.align (output, scene.guess);
  EXPECT_FALSE (reg.hasConverged ());
  EXPECT_EQ (reg.getResult ().iterations, 0);
  EXPECT_LT ((reg.getFinalTransformation () - scene.guess).cwiseAbs ().maxCoeff (), 1e-5f);
  EXPECT_EQ (reg.getFinalCoefficients (), Eigen::VectorXf (Eigen::VectorXf::Zero (2)));
  // The output is the mean shape placed by the guess.
  ASSERT_EQ (output.size (), scene.family.n);
  const SubspaceModel::Shape placed = scene.family.model->reconstruct (Eigen::VectorXd (), scene.guess.cast<double> ());
  EXPECT_LT ((output[7].getVector3fMap ().cast<double> () - placed.col (7)).norm (), 1e-5);

  // One iteration is not enough from 20° either.
  reg.setMaximumIterations (1);
  reg.align (output, scene.guess);
  EXPECT_FALSE (reg.hasConverged ());
  EXPECT_EQ (reg.getResult ().iterations, 1);
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceRegistration, NormalsFromSetterEqualNormalsFromFields)
{
  const Scene scene (4);
  const auto with_normals = scene.family.target (scene.beta_true, scene.t_true, 8000);
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz (new pcl::PointCloud<pcl::PointXYZ>);
  pcl::PointCloud<pcl::Normal>::Ptr normals (new pcl::PointCloud<pcl::Normal>);
  for (const auto& p : *with_normals) {
    xyz->push_back (pcl::PointXYZ (p.x, p.y, p.z));
    normals->push_back (pcl::Normal (p.normal_x, p.normal_y, p.normal_z));
  }
  Registration a;
  a.setModel (scene.family.model);
  a.setInputTarget (with_normals);
  pcl::PointCloud<pcl::PointXYZ> out_a, out_b;
  a.align (out_a, scene.guess);

  pcl_subsym::SubspaceRegistration<pcl::PointXYZ, pcl::PointXYZ> b;
  b.setModel (scene.family.model);
  b.setInputTarget (xyz);
  b.setInputTargetNormals (normals);
  b.align (out_b, scene.guess);
  EXPECT_TRUE (a.hasConverged ());
  EXPECT_EQ (a.getFinalTransformation (), b.getFinalTransformation ());
  EXPECT_EQ (a.getFinalCoefficients (), b.getFinalCoefficients ());
  EXPECT_EQ (a.getResult ().iterations, b.getResult ().iterations);

  // Mismatched normal count: an error, nothing fitted.
  normals->resize (10);
  b.align (out_b, scene.guess);
  EXPECT_FALSE (b.hasConverged ());
  EXPECT_TRUE (out_b.empty ());
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceRegistration, PointToPointWithoutNormals)
{
  const Scene scene (5);
  const auto dense = scene.family.target (scene.beta_true, scene.t_true, 40000);
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz (new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : *dense)
    xyz->push_back (pcl::PointXYZ (p.x, p.y, p.z));
  pcl_subsym::SubspaceRegistration<pcl::PointXYZ, pcl::PointXYZ> reg;
  reg.setModel (scene.family.model);
  reg.setInputTarget (xyz);
  reg.setMaximumIterations (300);
  pcl::PointCloud<pcl::PointXYZ> output;
  reg.align (output, scene.guess);
  const SubspaceFitResult& r = reg.getResult ();
  recordErrors ("point_to_point", scene, r);
  // Point-to-point on samples is biased by about the sample spacing and converges slowly:
  // looser bounds.
  EXPECT_LT (scene.rotationError (r.transformation), 1.0);
  EXPECT_LT (scene.translationError (r.transformation), 0.01);
  EXPECT_LT (scene.coefficientError (r.coefficients), 0.05);

  // Forcing point-to-point on a target with normals gives the same as having none.
  Registration forced;
  forced.setModel (scene.family.model);
  forced.setInputTarget (dense);
  forced.setUsePointToPlane (false);
  forced.setMaximumIterations (300);
  pcl::PointCloud<pcl::PointXYZ> out2;
  forced.align (out2, scene.guess);
  EXPECT_EQ (forced.getFinalTransformation (), reg.getFinalTransformation ());
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceRegistration, JointSolverConverges)
{
  const Scene scene (6);
  Registration reg;
  reg.setModel (scene.family.model);
  reg.setInputTarget (scene.family.target (scene.beta_true, scene.t_true, 20000));
  reg.setSolver (Registration::Solver::Joint);
  pcl::PointCloud<pcl::PointXYZ> output;
  reg.align (output, scene.guess);
  const SubspaceFitResult& r = reg.getResult ();
  recordErrors ("joint", scene, r);
  expectRecovered ("joint", scene, r);
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceRegistration, RegularizationPullsCoefficientsTowardsZero)
{
  const Scene scene (7);
  const auto target = scene.family.target (scene.beta_true, scene.t_true, 20000);
  pcl::PointCloud<pcl::PointXYZ> output;
  double previous = std::numeric_limits<double>::infinity ();
  for (const double w : {0.0, 1e4, 1e6}) {
    Registration reg;
    reg.setModel (scene.family.model);
    reg.setInputTarget (target);
    reg.setRegularization (w);
    reg.align (output, scene.guess);
    const double m = reg.getMahalanobisDistance ();
    EXPECT_LT (m, previous) << "w = " << w;
    previous = m;
    if (w == 0.0)
      EXPECT_LT (scene.coefficientError (reg.getFinalCoefficients ()), 0.02);
  }
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceRegistration, IndicesFitAPartOfTheModelToAPartialTarget)
{
  const Scene scene (8);
  // The target lacks the part s_x < −0.3; only model points with s_x > 0 take part.
  const auto target = scene.family.target (scene.beta_true, scene.t_true, 20000, -0.3);
  pcl::IndicesPtr indices (new pcl::Indices);
  for (std::size_t j = 0; j < scene.family.n; ++j)
    if (scene.family.samples[j].x () > 0.0)
      indices->push_back (static_cast<pcl::index_t> (j));
  for (const auto solver : {Registration::Solver::Alternating, Registration::Solver::Joint}) {
    Registration reg;
    reg.setModel (scene.family.model);
    reg.setInputTarget (target);
    reg.setIndices (indices);
    reg.setMaxCorrespondenceDistance (0.1 * scene.family.size);
    reg.setSolver (solver);
    pcl::PointCloud<pcl::PointXYZ> output;
    reg.align (output, scene.guess);
    const SubspaceFitResult& r = reg.getResult ();
    recordErrors (solver == Registration::Solver::Joint ? "partial_joint" : "partial", scene, r);
    ASSERT_EQ (output.size (), indices->size ());
    expectRecovered (solver == Registration::Solver::Joint ? "partial_joint" : "partial", scene, r);
    for (const auto& c : reg.getCorrespondences ())
      EXPECT_GT (scene.family.samples[static_cast<std::size_t> (c.index_query)].x (), 0.0);
  }
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceRegistration, LearnedModelFitsANewInstance)
{
  // End to end: a model learned from examples in random poses (Procrustes + PCA), then
  // fitted to a dense target of a new member of the family. The fitted model points must
  // land on their true positions (the learned model keeps the sample correspondence).
  const Family family;
  Rng rng (31);
  std::vector<Eigen::Vector2d, Eigen::aligned_allocator<Eigen::Vector2d>> cs;
  for (int i = 0; i < 12; ++i)
    cs.emplace_back (0.5 * rng.gaussian (), 0.5 * rng.gaussian ());
  Eigen::Vector2d mean_c = Eigen::Vector2d::Zero ();
  for (const auto& c : cs)
    mean_c += c / static_cast<double> (cs.size ());
  SubspaceModel::ShapeList examples;
  for (auto& c : cs) {
    c -= mean_c;
    const Eigen::Matrix3d r = randomRotation (rng);
    const Eigen::Vector3d t = 3.0 * randomUnit (rng);
    SubspaceModel::Shape s (3, static_cast<Eigen::Index> (family.n));
    for (std::size_t j = 0; j < family.n; ++j)
      s.col (static_cast<Eigen::Index> (j)) = r * family.point (family.samples[j], family.rq * c) + t;
    examples.push_back (s);
  }
  SubspaceModel::Ptr learned (new SubspaceModel);
  ASSERT_TRUE (learned->build (examples));
  ASSERT_EQ (learned->getDimension (), 2);

  const Eigen::Vector2d c_new (0.4, 0.3);
  Eigen::Matrix4d t_new = Eigen::Matrix4d::Identity ();
  t_new.topLeftCorner<3, 3> () = randomRotation (rng);
  t_new.topRightCorner<3, 1> () << -1.0, 0.5, 2.0;
  // Initial guess: the new instance's pose relative to the learned frame, 15° / 10 % off.
  const SubspaceModel::Shape truth_points = [&] {
    SubspaceModel::Shape s (3, static_cast<Eigen::Index> (family.n));
    for (std::size_t j = 0; j < family.n; ++j)
      s.col (static_cast<Eigen::Index> (j)) =
          t_new.topLeftCorner<3, 3> () * family.point (family.samples[j], family.rq * c_new) +
          t_new.topRightCorner<3, 1> ();
    return (s);
  }();
  const Eigen::Matrix4d pose = learned->project (truth_points).transformation;
  Eigen::Matrix4d delta = Eigen::Matrix4d::Identity ();
  delta.topLeftCorner<3, 3> () = Eigen::AngleAxisd (15.0 / kRadToDeg, randomUnit (rng)).toRotationMatrix ();
  delta.topRightCorner<3, 1> () = 0.1 * family.size * randomUnit (rng);

  Registration reg;
  reg.setModel (learned);
  reg.setInputTarget (family.target (family.rq * c_new, t_new, 20000));
  pcl::PointCloud<pcl::PointXYZ> output;
  reg.align (output, (pose * delta).cast<float> ());
  const SubspaceFitResult& r = reg.getResult ();
  EXPECT_TRUE (r.converged);
  double max_err = 0.0;
  for (std::size_t j = 0; j < output.size (); ++j)
    max_err = std::max (
        max_err,
        (output[j].getVector3fMap ().cast<double> () - truth_points.col (static_cast<Eigen::Index> (j))).norm ());
  ::testing::Test::RecordProperty ("learned_max_point_error_rel", std::to_string (max_err / family.size));
  EXPECT_LT (max_err, 0.005 * family.size);
  EXPECT_LT (r.mahalanobis, 3.0);
  EXPECT_LT (r.observed_mahalanobis, 3.0);
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceRegistration, RejectsBadInput)
{
  const Scene scene (9);
  const auto target = scene.family.target (scene.beta_true, scene.t_true, 2000);
  pcl::PointCloud<pcl::PointXYZ> output;

  Registration no_model;
  no_model.setInputTarget (target);
  no_model.setInputSource (pcl::PointCloud<pcl::PointXYZ>::ConstPtr (new pcl::PointCloud<pcl::PointXYZ> (3, 1)));
  no_model.align (output, scene.guess);
  EXPECT_FALSE (no_model.hasConverged ());
  EXPECT_TRUE (output.empty ());

  Registration reg;
  reg.setModel (scene.family.model);
  reg.setInputTarget (target);
  reg.setInitialCoefficients (Eigen::VectorXf::Zero (3));
  reg.align (output, scene.guess);
  EXPECT_FALSE (reg.hasConverged ());
  EXPECT_TRUE (output.empty ());

  // A user source cloud of the wrong size.
  reg.setInitialCoefficients (Eigen::VectorXf ());
  reg.setInputSource (pcl::PointCloud<pcl::PointXYZ>::ConstPtr (new pcl::PointCloud<pcl::PointXYZ> (5, 1)));
  reg.align (output, scene.guess);
  EXPECT_FALSE (reg.hasConverged ());
  EXPECT_TRUE (output.empty ());

  // The right size: its other fields ride along, and the fit works.
  pcl::PointCloud<pcl::PointXYZRGB>::Ptr coloured (
      new pcl::PointCloud<pcl::PointXYZRGB> (static_cast<std::uint32_t> (scene.family.n), 1));
  for (auto& p : *coloured)
    p.r = 200;
  pcl_subsym::SubspaceRegistration<pcl::PointXYZRGB, pcl::PointNormal> rgb;
  rgb.setInputSource (coloured);
  rgb.setModel (scene.family.model);
  rgb.setInputTarget (target);
  pcl::PointCloud<pcl::PointXYZRGB> out_rgb;
  rgb.align (out_rgb, scene.guess);
  EXPECT_TRUE (rgb.hasConverged ());
  ASSERT_EQ (out_rgb.size (), scene.family.n);
  EXPECT_EQ (out_rgb[3].r, 200);

  // Non-finite guess.
  Eigen::Matrix4f bad = scene.guess;
  bad (0, 3) = std::numeric_limits<float>::quiet_NaN ();
  rgb.align (out_rgb, bad);
  EXPECT_FALSE (rgb.hasConverged ());
  EXPECT_TRUE (out_rgb.empty ());
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceRegistration, ConvergesForManyPoses)
{
  // Not a lucky seed: 20 random poses and 20° / 10 % perturbations, complete target with
  // both solvers, and the target with a missing part under truncation.
  for (std::uint64_t seed = 100; seed < 120; ++seed) {
    const Scene scene (seed);
    const auto full = scene.family.target (scene.beta_true, scene.t_true, 20000);
    const auto holed = scene.family.target (scene.beta_true, scene.t_true, 20000, -0.3);
    for (int variant = 0; variant < 3; ++variant) {
      Registration reg;
      reg.setModel (scene.family.model);
      reg.setInputTarget (variant == 2 ? holed : full);
      if (variant == 1)
        reg.setSolver (Registration::Solver::Joint);
      if (variant == 2)
        reg.setMaxCorrespondenceDistance (0.05 * scene.family.size);
      pcl::PointCloud<pcl::PointXYZ> output;
      reg.align (output, scene.guess);
      const SubspaceFitResult& r = reg.getResult ();
      EXPECT_TRUE (r.converged) << "seed " << seed << " variant " << variant;
      EXPECT_LT (scene.rotationError (r.transformation), 0.5) << "seed " << seed << " variant " << variant;
      EXPECT_LT (scene.translationError (r.transformation), 0.005) << "seed " << seed << " variant " << variant;
      EXPECT_LT (scene.coefficientError (r.coefficients), 0.02) << "seed " << seed << " variant " << variant;
    }
  }
}

namespace
{

using XyzRegistration = pcl_subsym::SubspaceRegistration<pcl::PointXYZ, pcl::PointXYZ>;

/** Four model points 10 apart (the origin and the ends of the three axes) and one mode that
  * moves point 0 along x: small integers, so every coordinate and squared distance of the
  * fits below is exact in float and double. */
SubspaceModel::Ptr
cornerModel ()
{
  SubspaceModel::Shape b0 (3, 4);
  b0 << 0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 10.0;
  Eigen::MatrixXd basis = Eigen::MatrixXd::Zero (12, 1);
  basis (0, 0) = 1.0;
  SubspaceModel::Ptr model (new SubspaceModel);
  EXPECT_TRUE (model->setFromBasis (b0, basis, Eigen::VectorXd::Ones (1)));
  return (model);
}

/** The instance of cornerModel at β = 2 (point 0 at x = 2) translated by (1, 2, 3), with a
  * target point 0.5, 1, 1.5 and 2 above each of its points: squared distances 0.25, 1, 2.25
  * and 4. */
struct CornerScene
{
  SubspaceModel::Ptr model = cornerModel ();
  Eigen::Matrix4f guess = Eigen::Matrix4f::Identity ();
  Eigen::VectorXf beta0 = Eigen::VectorXf::Constant (1, 2.0f);
  pcl::PointCloud<pcl::PointXYZ>::Ptr target{new pcl::PointCloud<pcl::PointXYZ>};

  CornerScene ()
  {
    guess.topRightCorner<3, 1> () << 1.0f, 2.0f, 3.0f;
    target->push_back (pcl::PointXYZ (3.0f, 2.0f, 3.5f));
    target->push_back (pcl::PointXYZ (11.0f, 2.0f, 4.0f));
    target->push_back (pcl::PointXYZ (1.0f, 12.0f, 4.5f));
    target->push_back (pcl::PointXYZ (1.0f, 2.0f, 15.0f));
  }
};

} // namespace

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceRegistration, FitnessScoreIsPclsMeanSquaredDistance)
{
  // Nothing fitted (0 iterations), so the instance is exactly the one CornerScene describes.
  const CornerScene scene;
  XyzRegistration reg;
  reg.setModel (scene.model);
  reg.setInputTarget (scene.target);
  reg.setInitialCoefficients (scene.beta0);
  reg.setMaximumIterations (0);
  pcl::PointCloud<pcl::PointXYZ> output;
  reg.align (output, scene.guess);
  ASSERT_EQ (output.size (), 4u);
  EXPECT_EQ (output[0].getVector3fMap (), Eigen::Vector3f (3.0f, 2.0f, 3.0f));
  EXPECT_EQ (output[3].getVector3fMap (), Eigen::Vector3f (1.0f, 2.0f, 13.0f));

  EXPECT_EQ (reg.getFitnessScore (), (0.25 + 1.0 + 2.25 + 4.0) / 4.0);
  // max_range is a squared distance, as in PCL: 2.25 keeps the points up to distance 1.5.
  EXPECT_EQ (reg.getFitnessScore (2.25), (0.25 + 1.0 + 2.25) / 3.0);
  EXPECT_EQ (reg.getFitnessScore (1.0), (0.25 + 1.0) / 2.0);
  EXPECT_EQ (reg.getFitnessScore (0.2), std::numeric_limits<double>::max ());

  // The base class's score (not virtual) scores the source cloud under the final transform:
  // setModel's source holds the mean shape, whose point 0 sits at (1, 2, 3), at squared
  // distance 2² + 0.5² from its target point.
  pcl::Registration<pcl::PointXYZ, pcl::PointXYZ>& base = reg;
  EXPECT_EQ (base.getFitnessScore (), (4.25 + 1.0 + 2.25 + 4.0) / 4.0);
}

namespace
{

/** The family member of a scene as a PointXYZ target and its normals, and a registration on
  * them with point types that pcl::Registration::align accepts (PointSource = PointTarget). */
struct XyzTarget
{
  pcl::PointCloud<pcl::PointXYZ>::Ptr points{new pcl::PointCloud<pcl::PointXYZ>};
  pcl::PointCloud<pcl::Normal>::Ptr normals{new pcl::PointCloud<pcl::Normal>};

  XyzTarget (const Scene& scene, std::size_t m)
  {
    const auto with_normals = scene.family.target (scene.beta_true, scene.t_true, m);
    for (const auto& p : *with_normals) {
      points->push_back (pcl::PointXYZ (p.x, p.y, p.z));
      normals->push_back (pcl::Normal (p.normal_x, p.normal_y, p.normal_z));
    }
  }

  void
  configure (XyzRegistration& reg, const Scene& scene) const
  {
    reg.setModel (scene.family.model);
    reg.setInputTarget (points);
    reg.setInputTargetNormals (normals);
    reg.setMaxCorrespondenceDistance (0.1 * scene.family.size);
  }
};

} // namespace

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceRegistration, AlignThroughARegistrationPointerIsTheSameFit)
{
  const Scene scene (11);
  const XyzTarget target (scene, 8000);
  XyzRegistration direct;
  target.configure (direct, scene);
  pcl::PointCloud<pcl::PointXYZ> out_direct;
  direct.align (out_direct, scene.guess);

  // pcl::Registration::align (not virtual) runs here, then this class's computeTransformation.
  const XyzRegistration::Ptr derived (new XyzRegistration);
  target.configure (*derived, scene);
  const pcl::Registration<pcl::PointXYZ, pcl::PointXYZ>::Ptr base = derived;
  pcl::PointCloud<pcl::PointXYZ> out_base;
  base->align (out_base, scene.guess);

  EXPECT_TRUE (direct.hasConverged ());
  EXPECT_TRUE (base->hasConverged ());
  EXPECT_EQ (base->getFinalTransformation (), direct.getFinalTransformation ());
  EXPECT_EQ (derived->getFinalCoefficients (), direct.getFinalCoefficients ());
  EXPECT_EQ (derived->getResult ().iterations, direct.getResult ().iterations);
  EXPECT_EQ (derived->getResult ().observed_mahalanobis, direct.getResult ().observed_mahalanobis);
  ASSERT_EQ (out_base.size (), scene.family.n);
  ASSERT_EQ (out_direct.size (), scene.family.n);
  for (std::size_t j = 0; j < out_base.size (); ++j)
    EXPECT_EQ (out_base[j].getVector3fMap (), out_direct[j].getVector3fMap ()) << "point " << j;

  // The one-argument overload: from the identity, in both.
  base->align (out_base);
  direct.align (out_direct);
  EXPECT_EQ (base->getFinalTransformation (), direct.getFinalTransformation ());
  EXPECT_EQ (base->hasConverged (), direct.hasConverged ());

  // The model-specific checks run inside computeTransformation, so the base's align fails
  // as this class's does: output cleared, not converged.
  derived->setModel (SubspaceModel::ConstPtr ());
  base->align (out_base, scene.guess);
  EXPECT_FALSE (base->hasConverged ());
  EXPECT_TRUE (out_base.empty ());
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceRegistration, IterationLimitIsNotConvergence)
{
  const Scene scene (12);
  const XyzTarget target (scene, 8000);
  const XyzRegistration::Ptr derived (new XyzRegistration);
  target.configure (*derived, scene);
  const pcl::Registration<pcl::PointXYZ, pcl::PointXYZ>::Ptr reg = derived;
  pcl::PointCloud<pcl::PointXYZ> output;
  reg->align (output, scene.guess);
  ASSERT_TRUE (reg->hasConverged ());
  const int needed = derived->getResult ().iterations;
  ASSERT_GT (needed, 1);
  ASSERT_LT (needed, reg->getMaximumIterations ());
  const Eigen::Matrix4f converged_t = reg->getFinalTransformation ();

  // Allowed exactly the iterations it needs: the criterion is met on the last one.
  reg->setMaximumIterations (needed);
  reg->align (output, scene.guess);
  EXPECT_TRUE (reg->hasConverged ());
  EXPECT_EQ (derived->getResult ().iterations, needed);
  EXPECT_EQ (reg->getFinalTransformation (), converged_t);

  // One fewer: the limit ends the fit before the criterion is met, which is not convergence
  // (pcl::IterativeClosestPoint would report it as converged). The state after the last
  // iteration is still the result.
  reg->setMaximumIterations (needed - 1);
  reg->align (output, scene.guess);
  EXPECT_FALSE (reg->hasConverged ());
  EXPECT_FALSE (derived->getResult ().converged);
  EXPECT_EQ (derived->getResult ().iterations, needed - 1);
  EXPECT_EQ (output.size (), scene.family.n);
  EXPECT_NE (reg->getFinalTransformation (), converged_t);
  EXPECT_NE (reg->getFinalTransformation (), scene.guess);
}

//////////////////////////////////////////////////////////////////////////////////////////////
TEST (SubspaceRegistration, SourcePositionsAreNotUsed)
{
  const Scene scene (13);
  const auto target = scene.family.target (scene.beta_true, scene.t_true, 8000);
  Registration installed;
  installed.setModel (scene.family.model);
  installed.setInputTarget (target);
  pcl::PointCloud<pcl::PointXYZ> out_installed;
  installed.align (out_installed, scene.guess);
  // setModel's source holds the mean shape, rounded to float.
  const SubspaceModel::Shape& b0 = scene.family.model->getMean ();
  ASSERT_EQ (installed.getInputSource ()->size (), scene.family.n);
  for (std::size_t j = 0; j < scene.family.n; ++j)
    EXPECT_EQ ((*installed.getInputSource ())[j].getVector3fMap (),
               b0.col (static_cast<Eigen::Index> (j)).cast<float> ());

  // A source with other positions (far away, one of them NaN) gives the same fit.
  pcl::PointCloud<pcl::PointXYZ>::Ptr junk (new pcl::PointCloud<pcl::PointXYZ>);
  for (std::size_t j = 0; j < scene.family.n; ++j)
    junk->push_back (pcl::PointXYZ (1000.0f + static_cast<float> (j), -7.0f, 3.0f));
  (*junk)[5].y = std::numeric_limits<float>::quiet_NaN ();
  junk->is_dense = false;
  Registration user;
  user.setInputSource (junk);
  user.setModel (scene.family.model);
  user.setInputTarget (target);
  pcl::PointCloud<pcl::PointXYZ> out_user;
  user.align (out_user, scene.guess);
  EXPECT_TRUE (installed.hasConverged ());
  EXPECT_TRUE (user.hasConverged ());
  EXPECT_EQ (user.getFinalTransformation (), installed.getFinalTransformation ());
  EXPECT_EQ (user.getFinalCoefficients (), installed.getFinalCoefficients ());
  EXPECT_EQ (user.getResult ().iterations, installed.getResult ().iterations);
  ASSERT_EQ (out_user.size (), scene.family.n);
  for (std::size_t j = 0; j < out_user.size (); ++j)
    EXPECT_EQ (out_user[j].getVector3fMap (), out_installed[j].getVector3fMap ()) << "point " << j;
  EXPECT_EQ ((*junk)[7].x, 1007.0f); // not modified
}
