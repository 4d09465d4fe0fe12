/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Fitting an instance of a subspace model to a target cloud (Eq. 2 of Berner et al.
 * 2011; stage 7 "discrete refinement" of the pipeline): truncated point-to-plane ICP
 * alternating with the projection of the correspondences onto the subspace coefficients.
 */
#pragma once

#include <pcl_subsym/subspace/subspace_model.h>

#include <pcl/correspondence.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/registration.h>

#include <Eigen/Core>

#include <limits>
#include <memory>
#include <string>

namespace pcl_subsym
{

/** \brief The result of one subspace fit, as a small value (in the manner of Open3D's
  * RegistrationResult).
  * \note Berner et al. 2011, §3 (Eq. 2), §4.1 ("Discrete refinement")
  */
struct SubspaceFitResult
{
  /** \brief Rigid transform T from the model frame to the target frame: the fitted
    * instance is T (b0 + Bβ). */
  Eigen::Matrix4f transformation = Eigen::Matrix4f::Identity ();
  /** \brief Subspace coefficients β of the fitted instance. */
  Eigen::VectorXf coefficients;
  /** \brief Open3D's fitness: the fraction of the fitted model points (the indices) that
    * have a target point within the truncation distance (getMaxCorrespondenceDistance). */
  double fitness = 0.0;
  /** \brief Open3D's inlier RMSE: root mean square Euclidean distance of those inlier
    * correspondences (0 if there are none). */
  double rmse = 0.0;
  /** \brief Mahalanobis distance of the fitted shape b0 + Bβ (in the span, so only the
    * coefficient term: sqrt(Σ β_k²/(λ_k + σ²))). */
  double mahalanobis = std::numeric_limits<double>::infinity ();
  /** \brief Mahalanobis distance of the observed shape: every fitted model point with an
    * inlier correspondence moved by its residual (the normal component (q − p)·n n for
    * point-to-plane, q − p for point-to-point), pulled back into the model frame by T⁻¹;
    * includes the out-of-span term |r|²/σ² (see SubspaceModel). */
  double observed_mahalanobis = std::numeric_limits<double>::infinity ();
  /** \brief Whether a convergence criterion was met within the iteration limit. */
  bool converged = false;
  /** \brief Number of iterations performed. */
  int iterations = 0;
  PCL_MAKE_ALIGNED_OPERATOR_NEW
};

/** \brief SubspaceRegistration fits an instance of a SubspaceModel to a target cloud:
  * it minimises over the rigid transform T = (R, t) and the coefficients β
  *
  *     E(T, β) = Σ_i ( (R x_i(β) + t − q_i) · n_i )²  [+ w σ²/(3n) Σ_k β_k² / (λ_k + σ²)],
  *     x_i(β) = b0_i + B_i β,
  *
  * (Eq. 2), where x_i is model point i (the rows of the model's mean b0 and basis B), q_i
  * its closest target point and n_i the target normal there. Correspondences farther
  * than getMaxCorrespondenceDistance () (the truncation distance; default: none) are
  * dropped in each iteration, which makes the fit robust to far points and partial
  * targets. Without target normals (or with setUsePointToPlane (false)) the point-to-point
  * distance |R x_i + t − q_i|² is used instead.
  *
  * Each iteration (§3: "iteratively computing the best rigid match to closest model
  * points, using ICP, and projecting the corresponding points into the PCA space"):
  *  1. closest target point of every current model point (the search method of the
  *     pcl::Registration base, a k-d tree on the target), truncated;
  *  2. (Solver::Alternating, default) a rigid update by linearised point-to-plane least
  *     squares (small rotation about the instance's centroid plus translation, applied
  *     as an exact rotation), then, with the same correspondences and the new (R, t),
  *     the least-squares coefficients β (a d×d linear system); repeated
  *     getInnerIterations () times (default 5) on these correspondences. Solver::Joint
  *     solves one linearised (6 + d) system for all unknowns instead. Both steps carry a
  *     small Levenberg–Marquardt damping (setDamping, default 0.01) in the metric of
  *     point motion, which stops sliding along the target planes;
  *  3. convergence when the iteration moved the instance's centroid by at most
  *     sqrt(getTransformationEpsilon ()) (a squared distance, as in
  *     pcl::IterativeClosestPoint; default 0 = (1e-6 × model size)²), rotated it by an
  *     angle whose cosine is at least getTransformationRotationEpsilon () (0 = cos 1e-6)
  *     and changed β by at most getCoefficientEpsilon () (R^{3n} norm; 0 = 1e-6 |b0|),
  *     or when getEuclideanFitnessEpsilon () > 0 and the relative change of the mean
  *     squared residual fell below it. Reaching getMaximumIterations () without meeting a
  *     criterion is **not** convergence (unlike pcl::IterativeClosestPoint); the state
  *     after the last iteration is still returned. With 0 iterations nothing is fitted:
  *     T = guess, β = the initial coefficients, hasConverged () == false.
  *  Model size = root mean square distance of the points of b0 from their centroid.
  *
  * The linear systems are Jacobi-equilibrated and solved by a pseudo-inverse, so
  * directions the data do not constrain (a plane sliding in itself, a mode that only
  * moves points tangentially) are left unchanged instead of diverging. With a finite
  * truncation distance, one iteration moves no model point farther than that distance
  * (a trust region: correspondences are only trusted that far; the inner sweeps share
  * it), which keeps a few wrong early correspondences from throwing the fit away.
  *
  * Partial targets: model points without a target point within the truncation distance
  * do not take part; without truncation they pull the instance towards the rim of the
  * missing part, so set a truncation distance (a few times the expected residual) for
  * partial matches. A fit of a small part of the model can still settle in a wrong local
  * minimum with an unlikely β; the Mahalanobis distance (> 3) flags it (§4.1).
  *
  * Inputs: setModel (required); setInputTarget; target normals from the PointTarget
  * fields normal_x/y/z or, overriding them, setInputTargetNormals; initial guess
  * through align (output, guess); initial coefficients (setInitialCoefficients, default
  * 0). setIndices selects the model points that take part in the fit (e.g. the matched
  * part of a partial match).
  *
  * The source cloud and its positions: in pcl::Registration the source positions are the
  * points being aligned and the output is the source under the final transform. Here the
  * points being fitted are the model's, x_i(β) = b0_i + B_i β, which change shape as well
  * as pose, and the fit never reads the source positions. Source point i stands for model
  * point i: a source cloud the user sets (setInputSource) must have one point per model
  * point, in model order, and only its other fields (colour, normals, …) reach the output;
  * its positions may be anything. The source is optional: setModel installs one whose
  * positions are b0 (rounded to float), so that PCL code which does read the source
  * positions sees the mean shape. That code is pcl::Registration::getFitnessScore called
  * through a base-class pointer or reference (it is not virtual; it scores the source under
  * getFinalTransformation (), i.e. the mean shape rigidly placed, over all source points
  * rather than the indices) and the first call of a callback registered with
  * registerVisualizationCallback (the later ones show the fitted instance).
  *
  * Use through a pcl::Registration pointer: align () is not virtual in PCL, so such a call
  * runs pcl::Registration::align, which calls computeTransformation () here and gives the
  * same fit, bit for bit, as this class's align (). Two differences remain, both PCL's: it
  * applies a point representation set with setPointRepresentation () to the target search
  * (this class's align () searches on x, y, z), and when PCL's own checks fail (no source
  * or no target) it returns leaving the output and the previous result as they were (this
  * class's align () clears them). PCL 1.13's Registration::initCompute, which that align
  * runs, does not compile when PointSource ≠ PointTarget (it passes a source k-d tree
  * where a target one is expected), so this use needs equal point types: PointXYZ →
  * PointXYZ with setInputTargetNormals, PointNormal → PointNormal, ….
  *
  * Output of align (output, guess): the fitted instance T (b0 + Bβ) at the indices, other
  * fields copied from the source cloud, normals (if PointSource has them) rotated by R;
  * getFinalTransformation (), getFinalCoefficients (), hasConverged (),
  * getFitnessScore (), getMahalanobisDistance (), getCorrespondences () and the whole
  * SubspaceFitResult from getResult ().
  *
  * Holds shared, non-owning references to the model, the target, its normals and the
  * source cloud (none of them is modified); one instance must not run align () from two
  * threads at once; distinct instances may share a model and a target.
  *
  * \note Berner et al. 2011, §3 (Eq. 2: "the sum of squared point-to-plane distances
  * (with truncation for far away points to improve outlier robustness)") and §4.1
  * ("Discrete refinement").
  * \ingroup registration
  */
template <typename PointSource, typename PointTarget>
class SubspaceRegistration : public pcl::Registration<PointSource, PointTarget, float>
{
public:
  using Base = pcl::Registration<PointSource, PointTarget, float>;
  using PointCloudSource = typename Base::PointCloudSource;
  using PointCloudSourcePtr = typename PointCloudSource::Ptr;
  using PointCloudSourceConstPtr = typename PointCloudSource::ConstPtr;
  using PointCloudTarget = typename Base::PointCloudTarget;
  using PointCloudTargetPtr = typename PointCloudTarget::Ptr;
  using PointCloudTargetConstPtr = typename PointCloudTarget::ConstPtr;
  using NormalCloud = pcl::PointCloud<pcl::Normal>;
  using NormalCloudConstPtr = typename NormalCloud::ConstPtr;
  using Matrix4 = typename Base::Matrix4;

  using Ptr = std::shared_ptr<SubspaceRegistration<PointSource, PointTarget>>;
  using ConstPtr = std::shared_ptr<const SubspaceRegistration<PointSource, PointTarget>>;

  using Base::converged_;
  using Base::corr_dist_threshold_;
  using Base::correspondences_;
  using Base::euclidean_fitness_epsilon_;
  using Base::final_transformation_;
  using Base::force_no_recompute_;
  using Base::getClassName;
  using Base::indices_;
  using Base::input_;
  using Base::max_iterations_;
  using Base::min_number_correspondences_;
  using Base::nr_iterations_;
  using Base::previous_transformation_;
  using Base::reg_name_;
  using Base::target_;
  using Base::target_cloud_updated_;
  using Base::transformation_;
  using Base::transformation_epsilon_;
  using Base::transformation_rotation_epsilon_;
  using Base::tree_;
  using Base::update_visualizer_;

  /** \brief How each iteration updates (R, t) and β. */
  enum class Solver {
    Alternating, ///< rigid step, then the exact β step (the paper's alternation)
    Joint        ///< one linearised step for (R, t, β) together
  };

  /** \brief Constructor: at most 100 iterations, no truncation, point-to-plane when
    * normals exist, alternating solver with 5 inner sweeps, damping 0.01.
    */
  SubspaceRegistration ();

  // The two overloads below have the base's signatures and replace them; the
  // using-declaration keeps in view any other overload the base may have.
  using Base::align;

  /** \brief Fit the model to the target, starting from T = identity.
    * \param[out] output the fitted instance at the indices (cleared on failure)
    */
  void
  align (PointCloudSource& output)
  {
    align (output, Matrix4::Identity ());
  }

  /** \brief Fit the model to the target, starting from T = guess and β = the initial
    * coefficients. The same fit as pcl::Registration::align, which a call through a
    * base-class pointer runs; this class has its own because PCL 1.13's
    * Registration::initCompute, which the base's align runs, does not compile when
    * PointSource ≠ PointTarget (it passes a source k-d tree where a target one is
    * expected). Consequently setPointRepresentation () of the base is not used (the search
    * is on x, y, z).
    * \param[out] output the fitted instance at the indices (cleared on failure)
    * \param[in] guess the initial rigid transform T (model frame → target frame)
    */
  void
  align (PointCloudSource& output, const Matrix4& guess);

  /** \brief Set the subspace model to fit (required). Installs a source cloud with the
    * mean shape's positions unless the user set one (setInputSource).
    * \param[in] model the model (shared, not modified; must outlive align ())
    */
  void
  setModel (const SubspaceModel::ConstPtr& model);

  /** \brief \return the model. */
  SubspaceModel::ConstPtr
  getModel () const
  {
    return (model_);
  }

  /** \brief Set a source cloud: one point per model point, in model order. Its positions
    * are not used by the fit (the model supplies the points; see the class description);
    * its other fields are copied to the output.
    * \param[in] cloud the source cloud
    */
  void
  setInputSource (const PointCloudSourceConstPtr& cloud) override;

  /** \brief Set target normals, one per target point (overrides the normal fields of
    * PointTarget). Non-finite or zero normals exclude their points.
    * \param[in] normals the normals (nullptr = use the PointTarget fields, if any)
    * \note Berner et al. 2011, §3 (point-to-plane distance)
    */
  void
  setInputTargetNormals (const NormalCloudConstPtr& normals)
  {
    target_normals_ = normals;
  }

  /** \brief \return the target normals set by setInputTargetNormals (may be null). */
  NormalCloudConstPtr
  getInputTargetNormals () const
  {
    return (target_normals_);
  }

  /** \brief Use the point-to-plane distance when target normals are available (default
    * true); false forces point-to-point.
    * \param[in] use true for point-to-plane
    */
  void
  setUsePointToPlane (bool use)
  {
    use_point_to_plane_ = use;
  }

  /** \brief \return whether point-to-plane is used when normals are available. */
  bool
  getUsePointToPlane () const
  {
    return (use_point_to_plane_);
  }

  /** \brief Set the initial subspace coefficients β (default: empty = 0).
    * \param[in] coefficients size getModel ()->getDimension (), or empty
    */
  void
  setInitialCoefficients (const Eigen::VectorXf& coefficients)
  {
    initial_coefficients_ = coefficients;
  }

  /** \brief \return the initial coefficients (empty = 0). */
  const Eigen::VectorXf&
  getInitialCoefficients () const
  {
    return (initial_coefficients_);
  }

  /** \brief Set the convergence threshold on the change of β per iteration.
    * \param[in] epsilon an R^{3n} norm; ≤ 0 (default) = 1e-6 × |b0 − centroid|
    */
  void
  setCoefficientEpsilon (double epsilon)
  {
    coefficient_epsilon_ = epsilon;
  }

  /** \brief \return the coefficient convergence threshold (≤ 0 = automatic). */
  double
  getCoefficientEpsilon () const
  {
    return (coefficient_epsilon_);
  }

  /** \brief Set the weight w of the Mahalanobis prior w σ²/(3n) Σ_k β_k²/(λ_k + σ²)
    * added to the point-to-plane energy (σ = the model's getEffectiveSigma ()). w = 1
    * is the maximum a posteriori fit when each residual has variance σ²/(3n) (σ spread
    * over the 3n coordinates) and β ~ N(0, Λ + σ²I); larger w pulls β towards 0.
    * \param[in] weight w ≥ 0 (default 0: plain least squares, Eq. 2)
    * \note Berner et al. 2011, §4.1 (σ²I added to the covariance)
    */
  void
  setRegularization (double weight)
  {
    regularization_ = weight;
  }

  /** \brief \return the prior weight w. */
  double
  getRegularization () const
  {
    return (regularization_);
  }

  /** \brief Choose the update scheme (default Solver::Alternating, the paper's).
    * \param[in] solver Alternating or Joint
    */
  void
  setSolver (Solver solver)
  {
    solver_ = solver;
  }

  /** \brief \return the update scheme. */
  Solver
  getSolver () const
  {
    return (solver_);
  }

  /** \brief Set the damping μ of every linearised step: μ Σ_i |Δp_i|² (the motion of the
    * corresponded model points caused by the step) is added to the linearised energy, a
    * Levenberg–Marquardt term in the metric of point motion. Point-to-plane leaves
    * sliding along the target planes free; with several coupled unknowns (rigid motion
    * and modes on a partial target) an undamped joint step can slide far and diverge.
    * \param[in] damping μ ≥ 0 (default 0.01: motion along a plane costs 1 % of motion
    * across it; 0 = plain Gauss–Newton)
    */
  void
  setDamping (double damping)
  {
    damping_ = damping;
  }

  /** \brief \return the damping μ. */
  double
  getDamping () const
  {
    return (damping_);
  }

  /** \brief Set how many (rigid step, β step) alternations Solver::Alternating performs
    * on each set of correspondences before searching new ones. Plain block-coordinate
    * alternation converges slowly when the rigid motion and a mode are strongly coupled
    * (e.g. a stretch seen on half of the shape resembles a translation); a few inner
    * sweeps, which cost no nearest-neighbour search, cut the number of ICP iterations.
    * \param[in] iterations ≥ 1 (default 5; 1 = one rigid and one β step per iteration)
    * \note Berner et al. 2011, §3 ("iteratively computing the best rigid match ... and
    * projecting the corresponding points into the PCA space")
    */
  void
  setInnerIterations (int iterations)
  {
    inner_iterations_ = iterations;
  }

  /** \brief \return the number of inner alternations per iteration. */
  int
  getInnerIterations () const
  {
    return (inner_iterations_);
  }

  /** \brief \return the coefficients β of the last align (). */
  const Eigen::VectorXf&
  getFinalCoefficients () const
  {
    return (result_.coefficients);
  }

  /** \brief \return the Mahalanobis distance of the fitted shape of the last align ()
    * (SubspaceFitResult::mahalanobis).
    */
  double
  getMahalanobisDistance () const
  {
    return (result_.mahalanobis);
  }

  /** \brief \return the Mahalanobis distance of the observed shape of the last align ()
    * (SubspaceFitResult::observed_mahalanobis).
    */
  double
  getObservedMahalanobisDistance () const
  {
    return (result_.observed_mahalanobis);
  }

  /** \brief \return the whole result of the last align (). */
  const SubspaceFitResult&
  getResult () const
  {
    return (result_);
  }

  /** \brief \return the inlier correspondences of the final state (index_query = model
    * point, index_match = target point, distance = squared Euclidean distance). */
  const pcl::Correspondences&
  getCorrespondences () const
  {
    return (*correspondences_);
  }

  using Base::getFitnessScore;

  /** \brief PCL's fitness score (pcl::Registration::getFitnessScore) of the output: the
    * mean squared distance from the fitted model points (the fitted instance at the
    * indices) to their nearest target points, over the points whose squared distance is at
    * most max_range. As in PCL, max_range is compared with the squared distance: pass r² to
    * score the points within distance r. Unlike the base class, it scores the fitted
    * instance and not the source cloud under getFinalTransformation (): here the source
    * positions are not the points being fitted (see the class description). The base-class
    * version, which is not virtual, is what a call through a pcl::Registration pointer
    * gets.
    * \param[in] max_range the largest squared distance taken into account (default: all)
    * \return the score, or std::numeric_limits<double>::max () if no point is in range
    */
  double
  getFitnessScore (double max_range = std::numeric_limits<double>::max ());

protected:
  /** \brief The fit (called by align ()).
    * \param[out] output the fitted instance at the indices
    * \param[in] guess the initial T
    */
  void
  computeTransformation (PointCloudSource& output, const Matrix4& guess) override;

  /** \brief Check the model, source and target; (re)build the target search tree.
    * \return false (PCL_ERROR printed) if something is missing
    */
  bool
  initCompute ();

private:
  /** \brief The state of one fit (defined in the impl). */
  struct FitState;

  /** \brief Reset the result to "nothing fitted" and clear the output. */
  void
  fail (PointCloudSource& output);

  /** \brief Check the model, the parameters, the guess and the indices against each other.
    * \return false (PCL_ERROR printed) if the fit cannot run */
  bool
  checkInputs (const Matrix4& guess) const;

  /** \brief Unit target normals into fit.normals (empty: point-to-point).
    * \return false (PCL_ERROR printed) if the normal cloud does not match the target */
  bool
  loadTargetNormals (FitState& fit) const;

  /** \brief The fixed data of the fit (model size, prior, truncation, trust region) and the
    * starting instance (T = guess, β = the initial coefficients). */
  void
  initialiseFit (const Matrix4& guess, FitState& fit) const;

  /** \brief x = b0 + Bβ at the indices, from fit.beta. */
  void
  updatePoints (FitState& fit) const;

  /** \brief Correspondence estimation: the nearest target point of every current model
    * point, truncated, as residual rows and inlier correspondences. */
  void
  findCorrespondences (FitState& fit) const;

  /** \brief Mean squared residual of the current rows (0 without rows). */
  double
  meanSquaredResidual (const FitState& fit) const;

  /** \brief Transformation estimation: one iteration's update of (R, t) and β on the current
    * correspondences (Solver::Joint: one joint step about centroid; Solver::Alternating:
    * the inner rigid and β sweeps); updates fit.x. */
  void
  estimateTransformation (FitState& fit, const Eigen::Vector3d& centroid) const;

  /** \brief One damped, linearised least-squares step for the rigid unknowns (rotation ω
    * about c, translation τ), the coefficient change Δβ, or both; the others stay 0. */
  void
  solveStep (const FitState& fit, bool rigid, bool coefficients, Eigen::Vector3d& omega, Eigen::Vector3d& tau,
             Eigen::VectorXd& dbeta, const Eigen::Vector3d& c) const;

  /** \brief Scale a step down so that no model point moves farther than fit.max_step. */
  void
  limitStep (const FitState& fit, bool rigid, bool coefficients, const Eigen::Vector3d& c,
             Eigen::VectorXd& delta) const;

  /** \brief Apply a rigid increment to (fit.rot, fit.trans). */
  void
  applyRigid (FitState& fit, const Eigen::Vector3d& omega, const Eigen::Vector3d& tau, const Eigen::Vector3d& c) const;

  /** \brief Hand the current instance and correspondences to the visualisation callback. */
  void
  showIteration (const FitState& fit) const;

  /** \brief Final transforms, correspondences, result and output from the last state. */
  void
  storeResult (FitState& fit, const Eigen::Matrix4d& previous, PointCloudSource& output);

  SubspaceModel::ConstPtr model_;
  NormalCloudConstPtr target_normals_;
  bool use_point_to_plane_;
  Eigen::VectorXf initial_coefficients_;
  double coefficient_epsilon_;
  double regularization_;
  Solver solver_;
  double damping_;
  int inner_iterations_;
  /** \brief Whether input_ is the cloud setModel installed. */
  bool owns_source_;
  SubspaceFitResult result_;
  /** \brief The fitted instance in the target frame, at the indices (for getFitnessScore). */
  Eigen::Matrix3Xd fitted_points_;
};

} // namespace pcl_subsym

#ifdef PCL_NO_PRECOMPILE
#include <pcl_subsym/subspace/impl/subspace_registration.hpp>
#endif
