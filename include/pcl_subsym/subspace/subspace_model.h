/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The affine shape space of Eq. 1 of Berner et al. 2011 (stages 6 and 9 of the
 * pipeline): rigid motion factored out of k example shapes in correspondence by
 * generalized Procrustes analysis, the remaining variation by PCA, a Mahalanobis
 * distance with σ²I added to the covariance, projection and reconstruction.
 *
 * Pure Eigen: this header includes no PCL header (the cloud convenience functions are
 * templates that need nothing but cloud.size() and cloud[i].x/y/z).
 */
#pragma once

#include <Eigen/Core>
#include <Eigen/StdVector>

#include <cmath>
#include <cstddef>
#include <limits>
#include <memory>
#include <vector>

namespace pcl_subsym
{

/** \brief The rigid transform that best maps `from` onto `to` in the least-squares
  * sense (Kabsch / orthogonal Procrustes, no scaling):
  * argmin over R ∈ SO(3), t of Σ_j |R from_j + t − to_j|².
  *
  * t comes from the centroids, R from the SVD H = U S Vᵀ of the cross-covariance
  * H = Σ_j (from_j − c_from)(to_j − c_to)ᵀ as R = V diag(1, 1, s) Uᵀ with
  * s = sign det(V Uᵀ): when the best orthogonal matrix is a reflection (det < 0), the
  * singular vector of the smallest singular value is flipped so that R is always a
  * proper rotation (det R = +1). A mirrored copy is therefore never aligned by a
  * reflection; it stays misaligned and shows up as a large residual.
  * With fewer than three non-collinear points R is not unique; one minimiser is returned.
  *
  * \param[in] from 3×n source points (one point per column)
  * \param[in] to 3×n target points, same n, in correspondence with `from`
  * \return the 4×4 homogeneous transform [R t; 0 1]; identity if n = 0 or the sizes differ
  * \note Berner et al. 2011, §3 ("a polar decomposition to extract the rigid motion")
  */
Eigen::Matrix4d
estimateRigidTransform (const Eigen::Matrix3Xd& from, const Eigen::Matrix3Xd& to);

/** \brief SubspaceModel is the affine shape space of Eq. 1 (Berner et al. 2011, §3):
  * every example S_i of k shapes in correspondence (n points each) is written as
  *
  *     S_i = T_i ( b0 + Σ_{k=1..d} λ_k^(i) b_k ),
  *
  * with T_i a rigid motion (rotation + translation, no scale), b0 the mean shape and
  * b_1 … b_d an orthonormal basis of the variation.
  *
  * **Layout.** A shape is an Eigen::Matrix3Xd, one point per column. Its "long vector"
  * in R^{3n} is the column-major flattening (x1 y1 z1 x2 y2 z2 …), the layout of
  * getBasis (), getMeanVector () and buildFromVectors ().
  *
  * **Rigid factoring (generalized Procrustes).** Every example is centred at its
  * centroid c_i; the mean starts as the first centred example; then, until the mean
  * moves by less than getProcrustesTolerance () × |mean| (at most
  * getMaxProcrustesIterations () rounds): every centred example is rotated onto the
  * current mean by the optimal rotation (SVD of the 3×3 cross-covariance, reflections
  * excluded, see estimateRigidTransform ()), the mean is re-averaged, and the new mean
  * is rotated back onto the first centred example to fix the gauge. Hence b0 is centred
  * at the origin and oriented like the first example, and T_1 is (up to round-off) a
  * pure translation. **No scaling** is factored out: a scaled copy is a different
  * shape, and size variation is shape variation that PCA captures. **Mirrored copies**
  * are not aligned by a reflection (only proper rotations are used): a mirrored example
  * contributes its full mirror difference as variation, and a mirrored query shape gets
  * a large residual and hence a large Mahalanobis distance.
  *
  * **PCA.** With the aligned examples a_i (long vectors) and their mean b0, the
  * covariance is C = 1/max(k−1, 1) Σ_i (a_i − b0)(a_i − b0)ᵀ. Its eigenpairs come from
  * the k×k Gram matrix (XᵀX, X = [a_1 − b0 … a_k − b0]) when k < 3n (always the case for
  * a few instances of a detailed part), or from the 3n×3n covariance otherwise
  * (setPcaMethod forces either; both give the same result). A mode is kept when its
  * eigenvalue is at least getRelativeEigenvalueThreshold () × the largest (the paper's
  * 10 %), is numerically non-zero (> 1e-12 × the largest and > 1e-20 × |b0|²), and
  * the cap getMaxDimension () is not reached. Every basis vector has its entry of
  * largest magnitude positive (a deterministic sign). The example coefficients are
  * λ^(i) = Bᵀ (a_i − b0).
  *
  * **Mahalanobis distance.** For a shape y already in the model frame (a long vector),
  * with δ = y − b0, β = Bᵀδ and the residual r = δ − Bβ outside the span,
  *
  *     D(y) = sqrt( Σ_k β_k² / (λ_k + σ²)  +  |r|² / σ² ),
  *
  * which is exactly sqrt(δᵀ (B Λ Bᵀ + σ² I)⁻¹ δ): the Mahalanobis distance with respect to
  * the covariance of the kept modes plus σ²I (the discarded modes count as noise of
  * variance σ²). σ is a length in R^{3n} (the norm of the whole residual vector, not a
  * per-coordinate deviation): an out-of-space perturbation of norm s alone gives D = s/σ,
  * and per-coordinate noise of deviation ε contributes about ε sqrt(3n − d)/σ. The paper
  * (§4.1) rejects matches with D > 3; choose σ as the tolerated residual norm. The default
  * σ (setSigma (0)) is at least 1 % of the norm |b0| of the centred mean shape, so the distance
  * does not depend on the units; when the examples' residual outside the kept modes is
  * larger (getResidualSigma ()), that residual is σ. A shape in an arbitrary pose is first rigidly aligned
  * to b0 (estimateRigidTransform, as the examples were).
  *
  * Owns all its data (no references to the inputs are kept). const member functions
  * are thread-safe; build (), setFromBasis () and the setters must not run concurrently
  * with any other call on the same instance.
  *
  * \note Berner et al. 2011, §3 (Eq. 1) and §4.1 ("Building a discrete subspace model";
  * "discard matches with a distance larger than three times the standard deviation";
  * "we assume a small uniform covariance of σ²I in all directions").
  *
  * \code
  * pcl_subsym::SubspaceModel::ShapeList shapes; // 3 x n each, column j corresponding across shapes
  * pcl_subsym::SubspaceModel model;
  * if (model.build (shapes)) {
  *   const auto p = model.project (shapes[0]); // T, beta and the Mahalanobis distance of a shape
  *   std::cout << "dimension " << model.getDimension () << ", beta " << p.coefficients.transpose () << "\n";
  * }
  * \endcode
  */
class SubspaceModel
{
public:
  using Ptr = std::shared_ptr<SubspaceModel>;
  using ConstPtr = std::shared_ptr<const SubspaceModel>;
  /** \brief A shape: 3×n, one point per column. */
  using Shape = Eigen::Matrix3Xd;
  /** \brief A list of shapes in correspondence. */
  using ShapeList = std::vector<Shape>;
  /** \brief A list of 4×4 rigid transforms. */
  using TransformList = std::vector<Eigen::Matrix4d, Eigen::aligned_allocator<Eigen::Matrix4d>>;

  /** \brief How the PCA eigenproblem is solved. */
  enum class PcaMethod {
    Automatic, ///< Gram when k < 3n, covariance otherwise
    Gram,      ///< eigenvectors of the k×k Gram matrix XᵀX, mapped by X
    Covariance ///< eigenvectors of the 3n×3n covariance X Xᵀ
  };

  /** \brief The projection of a shape onto the model (see project ()). */
  struct Projection
  {
    /** \brief Rigid transform from the model frame to the shape's frame:
      * y ≈ R (b0 + Bβ) + t. */
    Eigen::Matrix4d transformation = Eigen::Matrix4d::Identity ();
    /** \brief Subspace coefficients β (size getDimension ()). */
    Eigen::VectorXd coefficients;
    /** \brief Norm |r| of the part of the aligned shape outside the span (R^{3n} norm). */
    double residual = 0.0;
    /** \brief Mahalanobis distance D (see the class documentation). */
    double mahalanobis = 0.0;
    EIGEN_MAKE_ALIGNED_OPERATOR_NEW
  };

  /** \brief Constructor: an empty model (getNumberOfPoints () == 0), paper defaults.
    */
  SubspaceModel ();

  // ------------------------------------------------------------------ parameters

  /** \brief Keep modes whose eigenvalue is at least this fraction of the largest.
    * Takes effect at the next build ().
    * \param[in] ratio in [0, 1] (default 0.1, the paper's 10 %)
    * \note Berner et al. 2011, §4.1 ("eigenvalues of at least 10 % of the (unsigned)
    * magnitude of the largest")
    */
  void
  setRelativeEigenvalueThreshold (double ratio)
  {
    relative_eigenvalue_threshold_ = ratio;
  }

  /** \brief \return the relative eigenvalue threshold (default 0.1). */
  double
  getRelativeEigenvalueThreshold () const
  {
    return (relative_eigenvalue_threshold_);
  }

  /** \brief Cap the number of kept modes. Takes effect at the next build ().
    * \param[in] max_dimension the largest dimension d; negative = no cap (the default)
    */
  void
  setMaxDimension (int max_dimension)
  {
    max_dimension_ = max_dimension;
  }

  /** \brief \return the dimension cap (negative = none). */
  int
  getMaxDimension () const
  {
    return (max_dimension_);
  }

  /** \brief Set σ, the standard deviation of the isotropic covariance σ²I added to the
    * PCA covariance in the Mahalanobis distance. A length in R^{3n}: the norm of a
    * residual vector that counts as one standard deviation.
    * \param[in] sigma σ > 0; 0 (the default) selects it from the data (see
    * getEffectiveSigma ())
    * \note Berner et al. 2011, §4.1 ("σ corresponds to the noise level in the data")
    */
  void
  setSigma (double sigma)
  {
    sigma_ = sigma;
  }

  /** \brief \return σ as set (0 = automatic). */
  double
  getSigma () const
  {
    return (sigma_);
  }

  /** \brief The floor of the automatic σ, relative to the norm of the centred mean shape
    * |b0| (default 0.01: a residual of 1 % of the shape's size is one standard deviation,
    * whatever the units). */
  void
  setRelativeSigmaFloor (double fraction)
  {
    relative_sigma_floor_ = fraction;
  }

  /** \brief \return the floor of the automatic σ, relative to |b0|. */
  double
  getRelativeSigmaFloor () const
  {
    return (relative_sigma_floor_);
  }

  /** \brief An absolute floor of the automatic σ, in the shape's units (default 0: none).
    * A model from a few examples has no residual left to measure its noise by (k examples
    * span k − 1 directions), yet a new shape still deviates by the error of the samples'
    * positions; a caller that knows that error (the sampling of the data the shapes come
    * from) sets it here. */
  void
  setSigmaFloor (double sigma)
  {
    sigma_floor_ = sigma;
  }

  /** \brief \return the absolute floor of the automatic σ. */
  double
  getSigmaFloor () const
  {
    return (sigma_floor_);
  }

  /** \brief \return the examples' RMS residual outside the kept modes, the noise the
    * discarded eigenvalues measure: sqrt (Σ_discarded λ (k − 1) / k) for k examples
    * (Σ_discarded λ = Σ_i |r_i|² / (k − 1)); 0 for a model without examples. */
  double
  getResidualSigma () const;

  /** \brief \return the σ in use: getSigma () if positive, else the largest of
    * getRelativeSigmaFloor () × |b0 − centroid(b0)|, getSigmaFloor () and
    * getResidualSigma () (0 for an empty model). A few examples leave little residual to measure, hence the floor; many
    * noisy ones measure their noise, which is what σ stands for.
    */
  double
  getEffectiveSigma () const;

  /** \brief Choose how the PCA eigenproblem is solved. Takes effect at the next build ().
    * \param[in] method Automatic (default), Gram or Covariance
    * \note Berner et al. 2011, §3 ("covariance analysis of the mean centered vertex sets")
    */
  void
  setPcaMethod (PcaMethod method)
  {
    pca_method_ = method;
  }

  /** \brief \return the PCA method. */
  PcaMethod
  getPcaMethod () const
  {
    return (pca_method_);
  }

  /** \brief Set the maximum number of generalized Procrustes rounds.
    * \param[in] iterations ≥ 1 (default 100)
    */
  void
  setMaxProcrustesIterations (int iterations)
  {
    max_procrustes_iterations_ = iterations;
  }

  /** \brief \return the maximum number of generalized Procrustes rounds. */
  int
  getMaxProcrustesIterations () const
  {
    return (max_procrustes_iterations_);
  }

  /** \brief Set the relative change of the mean at which Procrustes stops.
    * \param[in] tolerance |Δmean| / |mean| (default 1e-12)
    */
  void
  setProcrustesTolerance (double tolerance)
  {
    procrustes_tolerance_ = tolerance;
  }

  /** \brief \return the Procrustes stopping tolerance. */
  double
  getProcrustesTolerance () const
  {
    return (procrustes_tolerance_);
  }

  // ------------------------------------------------------------------ building

  /** \brief Build the model from k ≥ 1 example shapes in correspondence.
    * \param[in] shapes k shapes, each 3×n with the same n ≥ 1, all coordinates finite
    * \return false (PCL_ERROR printed, model emptied) on empty input, differing sizes,
    * non-finite coordinates or invalid parameters
    */
  bool
  build (const ShapeList& shapes);

  /** \brief Build the model from long vectors.
    * \param[in] vectors 3n×k, column i = example i flattened (x1 y1 z1 x2 …)
    * \return as build (const ShapeList&)
    */
  bool
  buildFromVectors (const Eigen::MatrixXd& vectors);

  /** \brief Build the model from point clouds in correspondence (point j of every
    * cloud corresponds), e.g. std::vector<pcl::PointCloud<pcl::PointXYZ>> or a vector of
    * pcl::PointCloud<PointT>::ConstPtr.
    * \param[in] clouds k clouds (or shared pointers to clouds) of n points each
    * \return as build (const ShapeList&); non-finite points make it fail
    */
  template <typename CloudOrPtrT>
  bool
  buildFromClouds (const std::vector<CloudOrPtrT>& clouds);

  /** \brief Convert a point cloud (anything with size () and operator[] returning a point
    * with x, y, z) to a 3×n shape.
    * \param[in] cloud the cloud
    * \return the shape, column j = point j
    */
  template <typename CloudT>
  static Shape
  shapeFromCloud (const CloudT& cloud);

  /** \brief Set the model directly from a mean, an orthonormal basis and its eigenvalues
    * (e.g. a model computed elsewhere or stored). Clears the per-example data.
    * \param[in] mean b0, 3×n (need not be centred)
    * \param[in] basis 3n×d with orthonormal columns (|BᵀB − I| ≤ 1e-6)
    * \param[in] eigenvalues d variances λ_k ≥ 0
    * \return false (PCL_ERROR printed, model emptied) on inconsistent or non-finite input
    */
  bool
  setFromBasis (const Shape& mean, const Eigen::MatrixXd& basis, const Eigen::VectorXd& eigenvalues);

  /** \brief Empty the model. */
  void
  clear ();

  // ------------------------------------------------------------------ the model

  /** \brief \return true if the model has at least one point (built or set). */
  bool
  empty () const
  {
    return (mean_.cols () == 0);
  }

  /** \brief \return n, the number of points of a shape (0 if empty). */
  std::size_t
  getNumberOfPoints () const
  {
    return (static_cast<std::size_t> (mean_.cols ()));
  }

  /** \brief \return d, the number of kept modes. */
  int
  getDimension () const
  {
    return (static_cast<int> (basis_.cols ()));
  }

  /** \brief \return k, the number of examples the model was built from (0 after
    * setFromBasis ()). */
  std::size_t
  getNumberOfExamples () const
  {
    return (aligned_examples_.size ());
  }

  /** \brief \return the mean shape b0 (3×n, centred at the origin after build ()). */
  const Shape&
  getMean () const
  {
    return (mean_);
  }

  /** \brief \return the mean shape b0 as a long vector (3n). */
  Eigen::VectorXd
  getMeanVector () const;

  /** \brief \return the basis B = [b_1 … b_d], 3n×d, orthonormal columns, ordered by
    * decreasing eigenvalue. */
  const Eigen::MatrixXd&
  getBasis () const
  {
    return (basis_);
  }

  /** \brief \return mode k (0-based) of the basis as a 3×n displacement field. */
  Shape
  getMode (int k) const;

  /** \brief \return the variances λ_1 ≥ … ≥ λ_d of the kept modes. */
  const Eigen::VectorXd&
  getEigenvalues () const
  {
    return (eigenvalues_);
  }

  /** \brief \return all min(k, 3n) covariance eigenvalues in decreasing order, before the
    * threshold (the kept ones after setFromBasis ()). */
  const Eigen::VectorXd&
  getAllEigenvalues () const
  {
    return (all_eigenvalues_);
  }

  /** \brief \return the per-example rigid transforms T_i (model frame → example frame):
    * S_i ≈ T_i (b0 + B λ^(i)). */
  const TransformList&
  getExampleTransforms () const
  {
    return (example_transforms_);
  }

  /** \brief \return the example coefficients λ^(i), d×k (column i = example i). */
  const Eigen::MatrixXd&
  getExampleCoefficients () const
  {
    return (example_coefficients_);
  }

  /** \brief \return the examples after rigid alignment, in the model frame. */
  const ShapeList&
  getAlignedExamples () const
  {
    return (aligned_examples_);
  }

  /** \brief \return the number of generalized Procrustes rounds the last build () took. */
  int
  getProcrustesIterations () const
  {
    return (procrustes_iterations_);
  }

  // ------------------------------------------------------------------ queries

  /** \brief Sample the shape space: b0 + Σ_k β_k b_k.
    * \param[in] coefficients β, size getDimension () (an empty vector means β = 0)
    * \return the shape in the model frame (empty 3×0 on a size mismatch)
    */
  Shape
  reconstruct (const Eigen::VectorXd& coefficients) const;

  /** \brief Sample the shape space and place the shape: T (b0 + Σ_k β_k b_k).
    * \param[in] coefficients β, size getDimension () (empty = 0)
    * \param[in] transformation rigid T (model frame → output frame)
    * \return the placed shape (empty 3×0 on a size mismatch)
    */
  Shape
  reconstruct (const Eigen::VectorXd& coefficients, const Eigen::Matrix4d& transformation) const;

  /** \brief Project a shape in any pose onto the model: rigid alignment of b0 to y
    * (estimateRigidTransform), then β = Bᵀ (Rᵀ (y − t) − b0), the residual and D.
    * \param[in] shape y, 3×n
    * \return the projection (empty coefficients and D = +inf on a size mismatch or an
    * empty model)
    * \note Berner et al. 2011, §3 ("we project the shape to the base space")
    */
  Projection
  project (const Shape& shape) const;

  /** \brief Project a partly observed shape onto the model: its NaN columns are the
    * missing points. Alternates the rigid fit of the model shape b0 + Bβ to the observed
    * columns (estimateRigidTransform) with the coefficients that fit them best under the
    * model's prior, β = (B_oᵀ B_o + σ² Λ⁻¹)⁻¹ B_oᵀ (Rᵀ (y_o − t) − b0_o) (B_o, b0_o: the
    * observed rows; the prior keeps β finite when the observed part does not see every
    * mode), from β = 0, until β changes by less than 1e-9 |b0| (at most 50 rounds).
    * reconstruct (coefficients, transformation) then gives the whole shape, the missing
    * points included. residual is the RMS distance of the observed points to the fitted
    * shape (per point, not the R^{3n} norm), mahalanobis that of β alone.
    * \param[in] shape y, 3×n, NaN columns missing
    * \return the projection (empty coefficients and D = +inf on a size mismatch, an
    * empty model or fewer than 3 observed points)
    * \note Berner et al. 2011, §5 ("Shape completion": "project the partial shape onto
    * the subspace") */
  Projection
  projectPartial (const Shape& shape) const;

  /** \brief Coefficients of a shape already in the model frame: β = Bᵀ (y − b0).
    * \param[in] shape y, 3×n, in the model frame
    * \return β (empty on a size mismatch)
    */
  Eigen::VectorXd
  projectAligned (const Shape& shape) const;

  /** \brief Mahalanobis distance D of a shape in any pose (aligned first, see project ()).
    * \param[in] shape y, 3×n
    * \return D (+inf on a size mismatch)
    */
  double
  mahalanobisDistance (const Shape& shape) const;

  /** \brief Mahalanobis distance D of a shape already in the model frame (no alignment).
    * \param[in] shape y, 3×n, in the model frame
    * \return D (+inf on a size mismatch)
    */
  double
  mahalanobisDistanceAligned (const Shape& shape) const;

  /** \brief Mahalanobis distance from coefficients and a residual norm:
    * sqrt(Σ β_k²/(λ_k + σ²) + residual²/σ²).
    * \param[in] coefficients β, size getDimension ()
    * \param[in] residual_norm |r|, the norm of the out-of-span part (default 0: a shape
    * of the space)
    * \return D (+inf on a size mismatch)
    */
  double
  mahalanobisDistanceOfCoefficients (const Eigen::VectorXd& coefficients, double residual_norm = 0.0) const;

private:
  /** \brief The build () work on validated long vectors (3n×k). */
  bool
  buildImpl (const ShapeList& shapes);

  /** \brief Check the parameters; PCL_ERROR and false when invalid. */
  bool
  validateParameters () const;

  double relative_eigenvalue_threshold_;
  int max_dimension_;
  double sigma_;
  double relative_sigma_floor_;
  double sigma_floor_ = 0.0;
  PcaMethod pca_method_;
  int max_procrustes_iterations_;
  double procrustes_tolerance_;

  /** \brief b0, 3×n. */
  Shape mean_;
  /** \brief B, 3n×d. */
  Eigen::MatrixXd basis_;
  /** \brief λ_1..λ_d. */
  Eigen::VectorXd eigenvalues_;
  /** \brief All eigenvalues before the threshold. */
  Eigen::VectorXd all_eigenvalues_;
  /** \brief T_i. */
  TransformList example_transforms_;
  /** \brief λ^(i), d×k. */
  Eigen::MatrixXd example_coefficients_;
  /** \brief Aligned examples in the model frame. */
  ShapeList aligned_examples_;
  /** \brief Procrustes rounds of the last build. */
  int procrustes_iterations_;
};

namespace detail
{
/** \brief The address of a cloud (see SubspaceModel::buildFromClouds). */
template <typename T>
inline const T*
cloudAddress (const T& cloud)
{
  return (&cloud);
}
/** \brief The cloud behind a shared pointer (nullptr if null). */
template <typename T>
inline const T*
cloudAddress (const std::shared_ptr<T>& cloud)
{
  return (cloud.get ());
}
/** \brief The cloud behind a shared pointer to const (nullptr if null). */
template <typename T>
inline const T*
cloudAddress (const std::shared_ptr<const T>& cloud)
{
  return (cloud.get ());
}
} // namespace detail

template <typename CloudT>
SubspaceModel::Shape
SubspaceModel::shapeFromCloud (const CloudT& cloud)
{
  Shape shape (3, static_cast<Eigen::Index> (cloud.size ()));
  for (std::size_t j = 0; j < cloud.size (); ++j) {
    const auto& p = cloud[j];
    shape.col (static_cast<Eigen::Index> (j)) << static_cast<double> (p.x), static_cast<double> (p.y),
        static_cast<double> (p.z);
  }
  return (shape);
}

template <typename CloudOrPtrT>
bool
SubspaceModel::buildFromClouds (const std::vector<CloudOrPtrT>& clouds)
{
  ShapeList shapes;
  shapes.reserve (clouds.size ());
  for (const auto& c : clouds) {
    const auto* cloud = detail::cloudAddress (c);
    // A null pointer becomes a 3×0 shape, which build () rejects by its size.
    shapes.push_back (cloud ? shapeFromCloud (*cloud) : Shape (3, 0));
  }
  return (build (shapes));
}

} // namespace pcl_subsym
