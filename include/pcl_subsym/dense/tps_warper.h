/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Thin-plate (Hessian) regularised deformable ICP on a regular grid: warps a source
 * patch S0 onto a target surface S1 given discrete point matches (stage 8 of the
 * pipeline, Berner et al. 2011 §4.2 "Dense Subspace Correspondences").
 */
#pragma once

#include <pcl/correspondence.h>
#include <pcl/pcl_base.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/surface/processing.h>

#include <Eigen/Core>

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

namespace pcl_subsym
{

/** \brief The result of one warp, as a small value (in the manner of Open3D's
  * RegistrationResult). Filled by TpsWarper::process ().
  * \note Berner et al. 2011, §4.2
  */
struct TpsWarpResult
{
  /** \brief Outer iterations run (steps of the λ_d schedule, iteration 0 included). */
  int iterations = 0;
  /** \brief Total conjugate-gradient iterations over all solves. */
  int cg_iterations = 0;
  /** \brief RMS of |f(x_i) − f_i| over the valid correspondences after the last solve
    * (absolute units). */
  double boundary_rms = 0.0;
  /** \brief RMS point-to-plane distance (n·(f(x) − q), absolute units) of the warped
    * source points (the indices) to their closest target points q, over those within the
    * truncation distance, after the last solve (0 if there are none). */
  double data_rms = 0.0;
  /** \brief Fraction of the finite source points (the indices) whose warped position has
    * a target point within the truncation distance, after the last solve. */
  double data_inlier_fraction = 0.0;
  /** \brief The last solve met the CG tolerance and either the final λ_d is 0 (one
    * solve is the global optimum) or an iteration at the final λ_d moved no grid node
    * by more than getConvergenceThreshold () × the cell size. */
  bool converged = false;

  // ---- extras (not part of the original brief; useful for reports and pipelines)
  /** \brief Number of valid (finite) correspondences used. */
  int num_correspondences = 0;
  /** \brief Grid cell size h in use (absolute units). */
  double cell_size = 0.0;
  /** \brief Grid nodes along x, y, z. */
  Eigen::Vector3i grid_size = Eigen::Vector3i::Zero ();
  /** \brief Truncation distance of the data term in use (absolute units). */
  double max_correspondence_distance = 0.0;
  /** \brief Largest node displacement change (absolute units) of the last iteration. */
  double last_change = 0.0;
};

/** \brief TpsWarper warps a source cloud S0 (setInputCloud) onto a target surface S1
  * with normals (setInputTarget), seeded by K discrete point matches (x_i, f_i)
  * (setCorrespondences): the regularised deformable ICP of Berner et al. 2011, §4.2,
  * after Allen et al. [ACP03].
  *
  * The map is f(x) = x + d(x), with the displacement d stored at the nodes of a regular
  * 3D grid (cell size h) and trilinearly interpolated. The grid covers the bounding box
  * B of the source points (the indices) and of the correspondence source points x_i,
  * with a margin of one cell on every side (plus the slack of rounding up, split
  * evenly). h = setGridCellSize () if > 0, else (longest side of B) /
  * setGridResolution () (default 16 cells). f minimises
  *
  *   E(d) = λ_d · 1/N Σ_j [ |f(x_j) − q_j| ≤ τ ] (n_jᵀ (f(x_j) − q_j))² / ℓ²      (data)
  *        + λ_r · ℓ² · 1/|V| ∫_V ‖H_f‖²_F dV                                    (regulariser)
  *        + λ_b · 1/K Σ_i ‖f(x_i) − f_i‖² / ℓ²                                  (boundary)
  *        + ε  · 1/M Σ_nodes ‖d − d₀‖² / ℓ²                                      (Tikhonov)
  *
  * where ℓ = the diagonal of B (so every weight is dimensionless: scaling all inputs by
  * 1000 changes nothing but the units), N = number of finite source points, q_j / n_j
  * the closest target point of f(x_j) and its normal (point-to-plane distance, truncated:
  * a source point whose closest target point is farther than τ contributes nothing),
  * K = number of valid correspondences, V = the grid's volume. So the data term is a mean
  * over the source points, the boundary term a mean over the correspondences, and the
  * Hessian term the mean of ‖H‖²_F over the grid: none changes with the point count, the
  * correspondence count or the grid resolution.
  *
  * Discretisation of ‖H_f‖²_F (H_f = H_d: all 3 × 9 second derivatives, for each output
  * component the three pure ones d²/dx², d²/dy², d²/dz² by the 3-node central difference
  * at every node with two neighbours on that axis, and the three mixed ones d²/dxdy, …
  * by the 4-node difference at every cell face centre, counted twice as the Frobenius
  * norm has both xy and yx): each of the six kinds is averaged over its own stencils and
  * divided by h⁴. Affine maps have zero energy exactly (the regulariser's null space is
  * the affine maps), so with ≥ 4 non-coplanar correspondences the first solve
  * reproduces an affine map exactly.
  *
  * Tikhonov term: d₀ is the least-squares affine fit to the correspondences (directions
  * in which the x_i have no spread — coplanar or collinear matches, K < 4 — are
  * completed: the normal of a coplanar set is mapped to the cross product of the mapped
  * in-plane axes, scaled to their geometric mean length, so a rotated planar instance
  * keeps its relief upright; remaining directions map to themselves), ε = 1e-6 ·
  * max(λ_b, λ_d). It makes the system positive definite for every input (coplanar
  * or fewer than 4 matches included) and fixes what no term determines (an affine shear
  * along the normal of coplanar data) to the affine fit; otherwise it is negligible, and
  * it is exactly zero for an affine map. d₀ is also the initial guess of the first solve.
  *
  * Iterations (§4.2: "We start with λ_d = 0 and progressively increase the weight for
  * the data term"): iteration 0 has λ_d = 0 — the convex, globally optimal fit to the
  * matches; iteration k ≥ 1 recomputes the closest target points of the current f(x_j)
  * (k-d tree, OpenMP) and uses λ_d · min(1, k / R) with R = max(1, ⌊(n − 1) / 2⌋) for
  * n = setMaximumIterations (): a linear ramp over the first half of the iterations, then
  * point-to-plane ICP steps at the final weight, stopped early once an iteration at the
  * final weight changes no node displacement by more than getConvergenceThreshold () · h.
  * Each iteration solves the sparse normal equations (3 unknowns per node, the
  * point-to-plane term couples them through n nᵀ) by Eigen's ConjugateGradient
  * (Jacobi preconditioner), warm-started from the previous solution (in increment form
  * A δ = b − A u). A solve stops when ‖b − A u‖ ≤ tol · ‖b − A u₀‖, u₀ the affine fit
  * d₀: the tolerance is relative to what the affine fit leaves, so a far translation or
  * a large rotation of the instance does not loosen it (and an exactly affine problem
  * needs no CG iteration at all). Only the lower triangle is stored (the pattern is
  * built once per process () straight from the grid stencils) and CG runs with
  * UpLo = Lower: half the memory traffic per product, and a single-threaded product —
  * with a full matrix and Lower|Upper, Eigen parallelises the product itself over
  * Eigen::nbThreads () threads whatever setNumberOfThreads () says, which for systems
  * this small is slower (one fork/join per CG iteration; 3–5 × slower on a loaded 2-core
  * machine).
  *
  * Defaults (chosen for the intended use — a 5–20k point patch, 100–400 matches from
  * feature lines, instances related by a rigid motion plus a smooth, low-frequency
  * variation):
  *  - λ_b = 1, λ_d = 1: a match and a surface point are trusted alike, per mean;
  *  - λ_r = 1e-6. The ℓ-normalisation makes the regulariser's natural scale small: a
  *    bend z += a (x/ℓ)² over a square patch has ℓ² ‖H‖² = 4 a²/ℓ² against a mean
  *    squared misfit of its best affine fit of ≈ 1.3e-3 a²/ℓ², so λ_r / λ_b = 1e-6
  *    gives up only ≈ 3000 λ_r / λ_b = 0.3 % of such a bend in the fit to the matches.
  *    Measured (10k-point patch with relief, affine map + a bend of amplitude 16 % of
  *    the diagonal, 200 matches): iteration 0 alone gives a median error of 2e-4 and a
  *    p95 of 2e-3 of the diagonal, the full schedule 2e-4 / 1.2e-3; with 0.3 % noise on
  *    the matches the warp error stays below the noise (p95 4e-3) where λ_r = 1e-7
  *    follows it (7e-3); 1e-5 and up visibly flatten the bend (p95 3.5e-3 and worse)
  *    and take more CG iterations;
  *  - 16 cells along the longest side: deformations between instances of a subspace
  *    symmetry are low-frequency (the surface detail comes from the data term snapping
  *    to the target, not from the grid); trilinear interpolation reproduces such a bend
  *    to ≈ a / 1000, and the results barely change between 12 and 24 cells. A flat
  *    10k-point patch (19 × 19 × 5 nodes) with 200 matches then warps in ≈ 0.15 s on one
  *    core (24 cells: ≈ 0.45 s); a cube-shaped source has ≈ 4 × the unknowns;
  *  - τ = 0 → 5 % of ℓ (0.05 × the diagonal of B): larger than what is left after the
  *    fit to the matches, small enough not to snap to neighbouring geometry;
  *  - 10 outer iterations (0, four ramp steps 0.25 … 1, up to five at the final λ_d),
  *    convergence threshold 1e-2 h;
  *  - CG tolerance 1e-4 (relative to the affine fit's residual, see above; 1e-6 gives
  *    the same error statistics at 3–4 × the CG iterations), at most 2000 CG iterations
  *    per solve.
  *
  * Output of process (output): every point of the input cloud (same size and order; the
  * indices only select the points that define the grid and the data term), with x, y, z
  * replaced by f(x) and, if PointT has normals, the normals mapped by the inverse
  * transpose of the Jacobian of f and renormalised. Other fields are copied.
  * Non-finite input points stay NaN (is_dense = false). Failures (no input, empty
  * target, no target point with a finite normal, no valid correspondence, bad
  * parameters, a grid of more than 2¹⁸ = 64³ nodes ≈ 0.4 GB of system matrix) print
  * PCL_ERROR and clear the output; nothing is printed on success.
  *
  * The grid is axis-aligned, so rotating all inputs rotates the result only up to the
  * discretisation; scaling or translating them changes nothing but the units.
  *
  * Holds shared, non-owning references to the source, the target and the target search
  * tree (none is modified, except that the tree is built on the target's valid points
  * unless it was handed over with force_no_recompute); one instance must not run
  * process () from two threads at once; warpPoint () is const and thread-safe; the
  * result does not depend on the number of threads.
  *
  * \note Berner et al. 2011, §4.2 ("regularized deformable ICP", thin-plate-spline
  * energy ‖H_f‖²_F, discrete matches as boundary conditions, λ_d annealed from 0,
  * finite-differences grid, conjugate gradients).
  * \ingroup surface
  *
  * \tparam PointT the source (reference) points, and the output's
  * \tparam PointTargetT the target's, which need normals (default pcl::PointNormal)
  *
  * \code
  * pcl_subsym::TpsWarper<pcl::PointNormal> warper;
  * warper.setInputCloud (reference);  // the region to deform
  * warper.setInputTarget (instance);  // pcl::PointCloud<pcl::PointNormal>, normals needed
  * warper.setCorrespondences (pairs); // pcl::Correspondences, reference -> instance
  * pcl::PointCloud<pcl::PointNormal> warped;
  * warper.process (warped); // getResult (): RMS residuals, iterations, convergence
  * \endcode
  */
template <typename PointT, typename PointTargetT = pcl::PointNormal>
class TpsWarper : public pcl::CloudSurfaceProcessing<PointT, PointT>
{
public:
  using Ptr = std::shared_ptr<TpsWarper<PointT, PointTargetT>>;
  using ConstPtr = std::shared_ptr<const TpsWarper<PointT, PointTargetT>>;
  using Base = pcl::CloudSurfaceProcessing<PointT, PointT>;
  using Base::deinitCompute;
  using Base::indices_;
  using Base::input_;

  using PointCloud = pcl::PointCloud<PointT>;
  /** \brief The target surface S1: any point type with a position and a normal
    * (PointNormal, PointXYZRGBNormal, PointXYZINormal, ...). */
  using TargetCloud = pcl::PointCloud<PointTargetT>;
  /** \brief Any PCL search over the target (by default a k-d tree, makeSearchKdTree). */
  using TargetTree = pcl::search::Search<PointTargetT>;

  /** \brief Constructor, with the defaults listed in the class documentation.
    * \param[in] nr_threads the number of threads of the closest-point queries (0 = all
    * cores, the default)
    */
  explicit TpsWarper (unsigned int nr_threads = 0);

  /** \brief \return the class name, "TpsWarper". */
  const std::string&
  getClassName () const
  {
    return (name_);
  }

  /** \brief Set the target surface S1 the source is warped onto.
    * \param[in] target points with normals (points or normals that are not finite are
    * ignored)
    * \note Berner et al. 2011, §4.2 (S1)
    */
  void
  setInputTarget (const typename TargetCloud::ConstPtr& target);

  /** \brief \return the target surface. */
  const typename TargetCloud::ConstPtr&
  getInputTarget () const
  {
    return (target_);
  }

  /** \brief Set the search tree of the closest-point queries on the target (optional; one
    * is built if not set).
    * \param[in] tree the tree
    * \param[in] force_no_recompute true if the tree is already built on the target (e.g.
    * shared by several warps onto the same S1): it is then used as it is; the indices it
    * returns must refer to the target cloud. Otherwise the tree is (re)built on the
    * target's finite points with finite normals on the next process ().
    * \note Berner et al. 2011, §4.2 ("closest model point")
    */
  void
  setTargetSearchMethod (const typename TargetTree::Ptr& tree, bool force_no_recompute = false);

  /** \brief \return the target search tree (null until set or built). */
  const typename TargetTree::Ptr&
  getTargetSearchMethod () const
  {
    return (tree_);
  }

  /** \brief Set the K discrete matches, the boundary conditions f(x_i) ≈ f_i.
    * \param[in] source_points the x_i on the source S0, one per column
    * \param[in] target_points the f_i, one per column (same number of columns); columns
    * with a non-finite entry in either matrix are skipped
    * \note Berner et al. 2011, §4.2 ("known discrete point-to-point matches (x_i, f_i)")
    */
  void
  setCorrespondences (const Eigen::Matrix3Xd& source_points, const Eigen::Matrix3Xd& target_points);

  /** \brief The same matches as index pairs, the way PCL's registration classes take
    * them: each pairs input point index_query (setInputCloud) with target point
    * index_match (setInputTarget), both set before this call. A pair with an index outside
    * either cloud becomes a non-finite column, skipped like any other. */
  void
  setCorrespondences (const pcl::Correspondences& correspondences);

  /** \brief \return the correspondence source points x_i as set. */
  const Eigen::Matrix3Xd&
  getCorrespondenceSourcePoints () const
  {
    return (corr_source_);
  }

  /** \brief \return the correspondence target points f_i as set. */
  const Eigen::Matrix3Xd&
  getCorrespondenceTargetPoints () const
  {
    return (corr_target_);
  }

  /** \brief Set the grid cell size h.
    * \param[in] h absolute cell size (> 0), or 0 (default) for (longest side of the
    * bounding box) / getGridResolution ()
    * \note Berner et al. 2011, §4.2 ("a simple spatial finite-differences grid")
    */
  void
  setGridCellSize (double h)
  {
    cell_size_ = h;
  }

  /** \brief \return the cell size as set (0 = automatic; the size in use is in
    * getResult ().cell_size). */
  double
  getGridCellSize () const
  {
    return (cell_size_);
  }

  /** \brief Set the number of cells along the longest side of the bounding box of the
    * source when the cell size is automatic.
    * \param[in] cells at least 1 (default 16)
    */
  void
  setGridResolution (int cells)
  {
    grid_resolution_ = cells;
  }

  /** \brief \return the number of cells along the longest side (automatic cell size). */
  int
  getGridResolution () const
  {
    return (grid_resolution_);
  }

  /** \brief Set λ_r, the weight of the thin-plate (Hessian) regulariser.
    * \param[in] lambda_r > 0 (default 1e-6; normalisation in the class documentation)
    * \note Berner et al. 2011, §4.2 (λ_r)
    */
  void
  setRegularizationWeight (double lambda_r)
  {
    lambda_r_ = lambda_r;
  }

  /** \brief \return λ_r. */
  double
  getRegularizationWeight () const
  {
    return (lambda_r_);
  }

  /** \brief Set λ_b, the weight of the boundary conditions (the discrete matches).
    * \param[in] lambda_b ≥ 0 (default 1)
    * \note Berner et al. 2011, §4.2 (λ_b)
    */
  void
  setBoundaryWeight (double lambda_b)
  {
    lambda_b_ = lambda_b;
  }

  /** \brief \return λ_b. */
  double
  getBoundaryWeight () const
  {
    return (lambda_b_);
  }

  /** \brief Set the final λ_d of the annealing schedule (λ_d starts at 0).
    * \param[in] lambda_d_final ≥ 0 (default 1); 0 = only the fit to the matches
    * \note Berner et al. 2011, §4.2 (λ_d)
    */
  void
  setDataWeight (double lambda_d_final)
  {
    lambda_d_ = lambda_d_final;
  }

  /** \brief \return the final λ_d. */
  double
  getDataWeight () const
  {
    return (lambda_d_);
  }

  /** \brief Set the number of outer iterations: iteration 0 has λ_d = 0 (the convex fit
    * to the matches), then λ_d rises linearly to its final value over the first half of
    * the remaining iterations and stays there (early stop on convergence).
    * \param[in] n at least 1 (default 10)
    */
  void
  setMaximumIterations (int n)
  {
    max_iterations_ = n;
  }

  /** \brief \return the number of outer iterations. */
  int
  getMaximumIterations () const
  {
    return (max_iterations_);
  }

  /** \brief Set the truncation distance τ of the data term: source points whose closest
    * target point is farther contribute nothing.
    * \param[in] d absolute distance (> 0), or 0 (default) for 5 % of the diagonal of the
    * bounding box of the source
    * \note Berner et al. 2011, §3, §4.2 (truncated closest-point distances)
    */
  void
  setMaxCorrespondenceDistance (double d)
  {
    max_corr_dist_ = d;
  }

  /** \brief \return τ as set (0 = automatic; the value in use is in
    * getResult ().max_correspondence_distance). */
  double
  getMaxCorrespondenceDistance () const
  {
    return (max_corr_dist_);
  }

  /** \brief Set the relative residual at which a CG solve stops: ‖b − A u‖ ≤ tol ·
    * ‖b − A u₀‖, u₀ the affine fit to the matches (see the class documentation).
    * \param[in] tol > 0 (default 1e-4)
    * \note Berner et al. 2011, §4.2 ("conjugate gradients")
    */
  void
  setCgTolerance (double tol)
  {
    cg_tolerance_ = tol;
  }

  /** \brief \return the CG tolerance. */
  double
  getCgTolerance () const
  {
    return (cg_tolerance_);
  }

  /** \brief Set the maximum number of CG iterations per solve.
    * \param[in] n at least 1 (default 2000)
    */
  void
  setCgMaxIterations (int n)
  {
    cg_max_iterations_ = n;
  }

  /** \brief \return the maximum number of CG iterations per solve. */
  int
  getCgMaxIterations () const
  {
    return (cg_max_iterations_);
  }

  /** \brief Set the convergence threshold of the outer iterations.
    * \param[in] fraction largest node displacement change, as a fraction of the cell
    * size, below which an iteration at the final λ_d ends the loop (≥ 0, default 1e-2)
    */
  void
  setConvergenceThreshold (double fraction)
  {
    convergence_threshold_ = fraction;
  }

  /** \brief \return the convergence threshold (fraction of the cell size). */
  double
  getConvergenceThreshold () const
  {
    return (convergence_threshold_);
  }

  /** \brief Set the number of threads of the closest-point queries.
    * \param[in] nr_threads the number of threads (0 = all cores)
    */
  void
  setNumberOfThreads (unsigned int nr_threads = 0);

  /** \brief \return the number of threads. */
  unsigned int
  getNumberOfThreads () const
  {
    return (threads_);
  }

  /** \brief Warp the input cloud; see the class documentation.
    * \param[out] output every input point warped, same size and order (cleared on
    * failure)
    */
  void
  process (PointCloud& output) override;

  /** \brief Evaluate f(p) = p + d(p) by trilinear interpolation of the grid
    * displacements; outside the grid the border cell's trilinear polynomial is
    * extrapolated (linear along each axis). Valid after a successful process ().
    * \param[in] p a position
    * \return f(p), or NaN if there is no grid (no successful process ()) or p is not
    * finite
    * \note Berner et al. 2011, §4.2 (f)
    */
  Eigen::Vector3d
  warpPoint (const Eigen::Vector3d& p) const;

  /** \brief The Jacobian ∂f/∂x of the trilinear interpolant (what the output normals
    * are mapped with).
    * \param[in] p a position
    * \return ∂f/∂x at p, or NaN like warpPoint ()
    * \note Berner et al. 2011, §4.2 (f)
    */
  Eigen::Matrix3d
  warpJacobian (const Eigen::Vector3d& p) const;

  /** \brief \return the result of the last process (). */
  const TpsWarpResult&
  getResult () const
  {
    return (result_);
  }

  /** \brief \return the grid's origin (position of node (0, 0, 0)) after process (). */
  const Eigen::Vector3d&
  getGridOrigin () const
  {
    return (origin_);
  }

  /** \brief \return the node displacements after process (), 3 per node, node
    * (i, j, k) at 3 (i + nx (j + ny k)). */
  const Eigen::VectorXd&
  getGridDisplacements () const
  {
    return (displacement_);
  }

protected:
  /** \brief Validate the inputs and parameters, then PCLBase's checks.
    * \return true if process () can proceed */
  bool
  initCompute ();

  /** \brief Build the grid, run the iterations, write the warped cloud.
    * \param[out] output the warped input cloud (cleared on failure)
    */
  void
  performProcessing (PointCloud& output) override;

private:
  /** \brief Trilinear stencil of p: the 8 node indices (corner c = cx + 2 cy + 4 cz) and
    * weights; the cell is clamped to the grid, the local coordinates are not. */
  void
  stencil (const Eigen::Vector3d& p, int nodes[8], double weights[8], Eigen::Vector3d& t) const;

  /** \brief Forget the grid and the result (failure). */
  void
  resetState ();

  /** \brief What the steps of one process () share: the inputs in double precision, the
    * grid's extent, the system matrix with its constant part, the source points' trilinear
    * stencils and the solver. Defined in impl/tps_warper.hpp, which has the sparse types,
    * so that this header needs only Eigen/Core. */
  struct WarpSystem;

  /** \brief The outer iterations' running state: the node displacements and what the
    * result reports about the solves. */
  struct WarpIterations
  {
    Eigen::VectorXd u;
    bool outer_converged = false;
    bool cg_ok = false;
    int iterations = 0;
    int cg_iterations = 0;
    double last_change = 0.0;
  };

  /** \brief Gather the finite source points (the indices) and the finite correspondences.
    * \return false (error printed) if there are none */
  bool
  collectInputs (WarpSystem& sys) const;

  /** \brief Build the target search tree on the target's finite points with finite normals,
    * unless it was handed over ready.
    * \return false (error printed) if there is no usable target point or tree */
  bool
  prepareTargetTree ();

  /** \brief Size the grid to the bounding box of the source and correspondence points, set
    * origin_, h_ and dims_, and the truncation distance.
    * \return false (error printed) if the box is degenerate or the grid too large */
  bool
  buildGrid (WarpSystem& sys);

  /** \brief Number the lower-triangle entries of every node's columns: the neighbours that
    * follow it, and where its columns start. */
  void
  countMatrixEntries (WarpSystem& sys) const;

  /** \brief Write the system matrix's row indices from the stencils (the values zeroed) and
    * the corner offset codes of a cell. */
  void
  buildSparsityPattern (WarpSystem& sys) const;

  /** \brief Add λ_r ℓ² ‖H‖²_F (pure and mixed second differences) to the matrix. */
  void
  assembleRegularizer (WarpSystem& sys) const;

  /** \brief Add the boundary term of the correspondences to the matrix and the right-hand
    * side. */
  void
  assembleBoundaryTerm (WarpSystem& sys) const;

  /** \brief Fit the affine map d₀ to the correspondences and add the Tikhonov term towards
    * it. */
  void
  assembleTikhonovTerm (WarpSystem& sys) const;

  /** \brief The trilinear stencil of every source point (computed once: f(x_j) is linear
    * in the node displacements with these weights). */
  void
  computeSourceStencils (WarpSystem& sys) const;

  /** \brief Warp the source points by u and find the closest target point of each. */
  void
  findClosestPoints (WarpSystem& sys, const Eigen::VectorXd& u) const;

  /** \brief Target point q and unit normal n of source point j.
    * \return false if it has none within the truncation distance */
  bool
  closestTargetOf (const WarpSystem& sys, std::size_t j, Eigen::Vector3d& q, Eigen::Vector3d& n) const;

  /** \brief Add the point-to-plane data term at weight lambda_d to the matrix and to rhs
    * (the closest points must be current). */
  void
  assembleDataTerm (WarpSystem& sys, double lambda_d, Eigen::VectorXd& rhs) const;

  /** \brief One CG solve in increment form from st.u; counts the CG iterations in st.
    * \return the new displacements */
  Eigen::VectorXd
  solveIncrement (WarpSystem& sys, const Eigen::VectorXd& rhs, WarpIterations& st) const;

  /** \brief \return the largest change of a node displacement from u to u_new */
  double
  largestNodeChange (const WarpSystem& sys, const Eigen::VectorXd& u_new, const Eigen::VectorXd& u) const;

  /** \brief \return true if the outer iterations stop after an iteration at ramp fraction
    * frac whose largest node change was last_change */
  bool
  outerConverged (const WarpSystem& sys, double frac, double last_change) const;

  /** \brief The annealed outer iterations, from the affine fit d₀. */
  void
  runIterations (WarpSystem& sys, WarpIterations& st) const;

  /** \brief Fill result_ from the solves and the fit of the final warp (displacement_ must
    * be set). */
  void
  fillResult (WarpSystem& sys, const WarpIterations& st);

  /** \brief Write every input point warped, with its normal mapped if PointT has one. */
  void
  writeOutput (PointCloud& output) const;

  std::string name_;
  typename TargetCloud::ConstPtr target_;
  typename TargetTree::Ptr tree_;
  bool force_no_recompute_;
  bool tree_dirty_;
  Eigen::Matrix3Xd corr_source_;
  Eigen::Matrix3Xd corr_target_;

  double cell_size_;
  int grid_resolution_;
  double lambda_r_;
  double lambda_b_;
  double lambda_d_;
  int max_iterations_;
  double max_corr_dist_;
  double cg_tolerance_;
  int cg_max_iterations_;
  double convergence_threshold_;
  unsigned int threads_;

  /** \brief The grid after process (): origin, cell size, nodes per axis (0 = none). */
  Eigen::Vector3d origin_;
  double h_;
  Eigen::Vector3i dims_;
  /** \brief 3 displacement components per node. */
  Eigen::VectorXd displacement_;
  TpsWarpResult result_;

public:
  PCL_MAKE_ALIGNED_OPERATOR_NEW
};

} // namespace pcl_subsym

#ifdef PCL_NO_PRECOMPILE
#include <pcl_subsym/dense/impl/tps_warper.hpp>
#endif
