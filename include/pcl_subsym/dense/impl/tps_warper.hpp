/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Implementation of TpsWarper (see tps_warper.h). Include this file to use the warper
 * with point types that src/dense/tps_warper.cpp does not instantiate.
 */
#pragma once

#include <pcl_subsym/dense/tps_warper.h>
#include <pcl_subsym/search/kdtree.h>
#include <pcl_subsym/threads.h>

#include <pcl/common/point_tests.h> // for pcl::isFinite
#include <pcl/surface/impl/processing.hpp>

#include <Eigen/Eigenvalues>
#include <Eigen/IterativeLinearSolvers>
#include <Eigen/LU>
#include <Eigen/Sparse>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace pcl_subsym
{
namespace detail
{

/** Largest grid accepted (nodes): 64³; the system matrix takes ≈ 1.6 kB per node. */
constexpr std::int64_t kTpsMaxGridNodes = std::int64_t (1) << 18;
/** Relative weight ε / max(λ_b, λ_d) of the Tikhonov term towards the affine fit. */
constexpr double kTpsTikhonov = 1e-6;
/** Automatic truncation distance, as a fraction of the bounding-box diagonal ℓ. */
constexpr double kTpsAutoTruncation = 0.05;
/** Eigenvalue ratio of the correspondences' covariance below which a direction counts as
  * having no spread in the affine fit (a singular-value ratio of 1 %). */
constexpr double kTpsAffineRank = 1e-4;
/** Number of distinct neighbour offsets of a node in the system matrix: the 27 of the
  * 3 × 3 × 3 block (trilinear terms, mixed differences) and ±2 along each axis (pure
  * second differences). */
constexpr int kTpsCodes = 33;

/** Offset code of the 3 × 3 × 3 neighbour (dx, dy, dz) ∈ {−1, 0, 1}³. */
constexpr int
tpsBlockCode (int dx, int dy, int dz)
{
  return ((dx + 1) + 3 * (dy + 1) + 9 * (dz + 1));
}

/** Offset code of (dx, dy, dz), or −1 if the matrix has no entry for it. */
inline int
tpsOffsetCode (int dx, int dy, int dz)
{
  if (std::abs (dx) <= 1 && std::abs (dy) <= 1 && std::abs (dz) <= 1)
    return (tpsBlockCode (dx, dy, dz));
  if (dy == 0 && dz == 0 && std::abs (dx) == 2)
    return (dx > 0 ? 27 : 28);
  if (dx == 0 && dz == 0 && std::abs (dy) == 2)
    return (dy > 0 ? 29 : 30);
  if (dx == 0 && dy == 0 && std::abs (dz) == 2)
    return (dz > 0 ? 31 : 32);
  return (-1);
}

/** Whether the node at offset (dx, dy, dz) has a larger linear index (the lexicographic
  * order of (dz, dy, dx)): the lower triangle stores only those neighbours. */
inline bool
tpsFollows (int dx, int dy, int dz)
{
  return (dz > 0 || (dz == 0 && (dy > 0 || (dy == 0 && dx > 0))));
}

/** \brief Least-squares affine map f ≈ A x + t of the correspondences (columns), with the
  * directions in which the x have no spread completed (see TpsWarper). */
inline void
fitTpsAffine (const Eigen::Matrix3Xd& x, const Eigen::Matrix3Xd& f, Eigen::Matrix3d& A, Eigen::Vector3d& t)
{
  const Eigen::Vector3d cx = x.rowwise ().mean ();
  const Eigen::Vector3d cf = f.rowwise ().mean ();
  const Eigen::Matrix3Xd X = x.colwise () - cx;
  const Eigen::Matrix3Xd F = f.colwise () - cf;
  const Eigen::Matrix3d C = X * X.transpose ();
  const Eigen::Matrix3d G = F * X.transpose ();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es (C);
  const Eigen::Vector3d ev = es.eigenvalues (); // ascending
  const Eigen::Matrix3d V = es.eigenvectors ();
  Eigen::Matrix3d AV; // column k: A v_k
  bool spread[3];
  int rank = 0;
  for (int k = 0; k < 3; ++k) {
    spread[k] = ev[2] > 0.0 && ev[k] > kTpsAffineRank * ev[2];
    if (spread[k]) {
      AV.col (k) = G * V.col (k) / ev[k];
      ++rank;
    }
  }
  if (rank == 2) {
    // Coplanar: the normal v0 goes to the cross product of the mapped in-plane axes,
    // scaled to their geometric mean length, with the orientation of (v0, v1, v2).
    const Eigen::Vector3d c = AV.col (1).cross (AV.col (2));
    const double c_norm = c.norm ();
    const double s = (V.col (1).cross (V.col (2)).dot (V.col (0)) >= 0.0) ? 1.0 : -1.0;
    AV.col (0) = (c_norm > 0.0 && std::isfinite (c_norm)) ? Eigen::Vector3d (s * c / std::sqrt (c_norm))
                                                          : Eigen::Vector3d (V.col (0));
  }
  else {
    for (int k = 0; k < 3; ++k)
      if (!spread[k])
        AV.col (k) = V.col (k);
  }
  A = AV * V.transpose ();
  t = cf - A * cx;
}

} // namespace detail

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
TpsWarper<PointT, PointTargetT>::TpsWarper (unsigned int nr_threads)
  : name_ ("TpsWarper")
  , force_no_recompute_ (false)
  , tree_dirty_ (true)
  , cell_size_ (0.0)
  , grid_resolution_ (16)
  , lambda_r_ (1e-6)
  , lambda_b_ (1.0)
  , lambda_d_ (1.0)
  , max_iterations_ (10)
  , max_corr_dist_ (0.0)
  , cg_tolerance_ (1e-4)
  , cg_max_iterations_ (2000)
  , convergence_threshold_ (1e-2)
  , threads_ (1)
  , origin_ (Eigen::Vector3d::Zero ())
  , h_ (0.0)
  , dims_ (Eigen::Vector3i::Zero ())
{
  setNumberOfThreads (nr_threads);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::setNumberOfThreads (unsigned int nr_threads)
{
  threads_ = threadCount (nr_threads);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::setInputTarget (const typename TargetCloud::ConstPtr& target)
{
  target_ = target;
  tree_dirty_ = true;
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::setTargetSearchMethod (const typename TargetTree::Ptr& tree, bool force_no_recompute)
{
  tree_ = tree;
  force_no_recompute_ = force_no_recompute;
  tree_dirty_ = true;
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::setCorrespondences (const Eigen::Matrix3Xd& source_points,
                                                     const Eigen::Matrix3Xd& target_points)
{
  corr_source_ = source_points;
  corr_target_ = target_points;
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::setCorrespondences (const pcl::Correspondences& correspondences)
{
  const Eigen::Index n = static_cast<Eigen::Index> (correspondences.size ());
  corr_source_.setConstant (3, n, std::numeric_limits<double>::quiet_NaN ());
  corr_target_.setConstant (3, n, std::numeric_limits<double>::quiet_NaN ());
  const std::size_t num_source = input_ ? input_->size () : 0, num_target = target_ ? target_->size () : 0;
  for (Eigen::Index j = 0; j < n; ++j) {
    const pcl::Correspondence& c = correspondences[static_cast<std::size_t> (j)];
    if (c.index_query < 0 || c.index_match < 0 || static_cast<std::size_t> (c.index_query) >= num_source ||
        static_cast<std::size_t> (c.index_match) >= num_target)
      continue;
    corr_source_.col (j) =
        (*input_)[static_cast<std::size_t> (c.index_query)].getVector3fMap ().template cast<double> ();
    corr_target_.col (j) =
        (*target_)[static_cast<std::size_t> (c.index_match)].getVector3fMap ().template cast<double> ();
  }
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::resetState ()
{
  origin_.setZero ();
  h_ = 0.0;
  dims_.setZero ();
  displacement_.resize (0);
  result_ = TpsWarpResult ();
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
bool
TpsWarper<PointT, PointTargetT>::initCompute ()
{
  const char* cls = getClassName ().c_str ();
  if (!input_) {
    PCL_ERROR ("[pcl_subsym::%s::process] No input cloud was given.\n", cls);
    return (false);
  }
  if (!pcl::PCLBase<PointT>::initCompute ()) {
    PCL_ERROR ("[pcl_subsym::%s::process] Invalid input cloud or indices.\n", cls);
    return (false);
  }
  auto finite_nonneg = [] (double v) { return (std::isfinite (v) && v >= 0.0); };
  if (!(finite_nonneg (lambda_r_) && lambda_r_ > 0.0) || !finite_nonneg (lambda_b_) || !finite_nonneg (lambda_d_)) {
    PCL_ERROR ("[pcl_subsym::%s::process] Weights must be finite with lambda_r > 0, lambda_b >= 0, "
               "lambda_d >= 0 "
               "(are %g, %g, %g).\n",
               cls, lambda_r_, lambda_b_, lambda_d_);
    return (false);
  }
  if (!finite_nonneg (cell_size_) || grid_resolution_ < 1) {
    PCL_ERROR ("[pcl_subsym::%s::process] Grid cell size must be >= 0 and the resolution >= 1 "
               "(are %g, %d).\n",
               cls, cell_size_, grid_resolution_);
    return (false);
  }
  if (max_iterations_ < 1 || cg_max_iterations_ < 1 || !(cg_tolerance_ > 0.0) || !std::isfinite (cg_tolerance_) ||
      !finite_nonneg (max_corr_dist_) || !finite_nonneg (convergence_threshold_)) {
    PCL_ERROR ("[pcl_subsym::%s::process] Invalid iteration parameters (iterations %d, CG "
               "iterations %d, CG tolerance %g, truncation %g, convergence %g).\n",
               cls, max_iterations_, cg_max_iterations_, cg_tolerance_, max_corr_dist_, convergence_threshold_);
    return (false);
  }
  if (!target_ || target_->empty ()) {
    PCL_ERROR ("[pcl_subsym::%s::process] No target cloud was given or it is empty.\n", cls);
    return (false);
  }
  if (corr_source_.cols () != corr_target_.cols ()) {
    PCL_ERROR ("[pcl_subsym::%s::process] Correspondence source and target points differ in "
               "number (%ld vs %ld).\n",
               cls, static_cast<long> (corr_source_.cols ()), static_cast<long> (corr_target_.cols ()));
    return (false);
  }
  if (corr_source_.cols () == 0) {
    PCL_ERROR ("[pcl_subsym::%s::process] No correspondences were given.\n", cls);
    return (false);
  }
  return (true);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::process (PointCloud& output)
{
  resetState ();
  if (!initCompute ()) {
    output.width = output.height = 0;
    output.clear ();
    return;
  }
  output.header = input_->header;
  performProcessing (output);
  deinitCompute ();
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::stencil (const Eigen::Vector3d& p, int nodes[8], double weights[8],
                                          Eigen::Vector3d& t) const
{
  const Eigen::Vector3d g = (p - origin_) / h_;
  int base[3];
  for (int a = 0; a < 3; ++a) {
    double fl = std::floor (g[a]);
    fl = std::min (std::max (fl, 0.0), static_cast<double> (dims_[a] - 2));
    base[a] = static_cast<int> (fl);
    t[a] = g[a] - fl;
  }
  const int nx = dims_[0], nxy = dims_[0] * dims_[1];
  const int b0 = base[0] + nx * base[1] + nxy * base[2];
  for (int c = 0; c < 8; ++c) {
    const int cx = c & 1, cy = (c >> 1) & 1, cz = (c >> 2) & 1;
    nodes[c] = b0 + cx + nx * cy + nxy * cz;
    weights[c] = (cx ? t[0] : 1.0 - t[0]) * (cy ? t[1] : 1.0 - t[1]) * (cz ? t[2] : 1.0 - t[2]);
  }
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
Eigen::Vector3d
TpsWarper<PointT, PointTargetT>::warpPoint (const Eigen::Vector3d& p) const
{
  if (dims_[0] < 2 || displacement_.size () == 0 || !p.allFinite ())
    return (Eigen::Vector3d::Constant (std::numeric_limits<double>::quiet_NaN ()));
  int nodes[8];
  double w[8];
  Eigen::Vector3d t;
  stencil (p, nodes, w, t);
  Eigen::Vector3d f = p;
  for (int c = 0; c < 8; ++c)
    f += w[c] * displacement_.template segment<3> (3 * static_cast<Eigen::Index> (nodes[c]));
  return (f);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
Eigen::Matrix3d
TpsWarper<PointT, PointTargetT>::warpJacobian (const Eigen::Vector3d& p) const
{
  if (dims_[0] < 2 || displacement_.size () == 0 || !p.allFinite ())
    return (Eigen::Matrix3d::Constant (std::numeric_limits<double>::quiet_NaN ()));
  int nodes[8];
  double w[8];
  Eigen::Vector3d t;
  stencil (p, nodes, w, t);
  Eigen::Matrix3d J = Eigen::Matrix3d::Identity ();
  for (int c = 0; c < 8; ++c) {
    const int cx = c & 1, cy = (c >> 1) & 1, cz = (c >> 2) & 1;
    const double wx = cx ? t[0] : 1.0 - t[0], wy = cy ? t[1] : 1.0 - t[1], wz = cz ? t[2] : 1.0 - t[2];
    const double sx = cx ? 1.0 : -1.0, sy = cy ? 1.0 : -1.0, sz = cz ? 1.0 : -1.0;
    const Eigen::Vector3d grad (sx * wy * wz, wx * sy * wz, wx * wy * sz);
    J += displacement_.template segment<3> (3 * static_cast<Eigen::Index> (nodes[c])) * grad.transpose () / h_;
  }
  return (J);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
struct TpsWarper<PointT, PointTargetT>::WarpSystem
{
  using SpMat = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;
  using Solver = Eigen::ConjugateGradient<SpMat, Eigen::Lower, Eigen::DiagonalPreconditioner<double>>;

  /** Offset code of a node's own entries (offset (0, 0, 0)). */
  static constexpr int self_code = detail::tpsBlockCode (0, 0, 0);

  // Inputs: the finite source points (the indices) and the K finite correspondences.
  std::vector<Eigen::Vector3d> src;
  Eigen::Index K = 0;
  Eigen::Matrix3Xd cx, cf;

  // Grid: ℓ (diagonal of the bounding box), cell size, truncation distance, nodes.
  double ell = 0.0;
  double h = 0.0;
  double tau = 0.0;
  std::int64_t n_nodes = 0;
  int nx = 0, ny = 0, nz = 0;
  int N = 0;
  Eigen::Index n3 = 0;

  // Lower-triangle layout: slot of each (node, offset code) among the node's neighbour
  // entries, entries of the neighbours per column, first entry of each node's columns.
  std::vector<int> local;
  std::vector<int> count;
  std::vector<Eigen::Index> node_start;
  Eigen::Index nnz = 0;
  /** Offset code of corner c relative to corner d of a cell. */
  int corner_code[8][8];

  // The system: matrix, the part of matrix and right-hand side that does not change
  // between iterations, and the affine fit d₀.
  SpMat A;
  std::vector<double> values_base;
  Eigen::VectorXd rhs_base;
  Eigen::VectorXd u0;

  // Data term: trilinear stencils of the source points, their warped positions and the
  // index of their closest target point (−1 if none).
  std::vector<std::array<int, 8>> src_nodes;
  std::vector<std::array<double, 8>> src_w;
  std::vector<Eigen::Vector3d> warped;
  std::vector<int> nn_index;

  Solver cg;

  Eigen::Index
  colStart (int b, int s) const
  {
    static constexpr int self_offset[3] = {0, 3, 5};
    return (node_start[b] + s * count[b] + self_offset[s]);
  }

  // Position of entry (3a + r, 3b + s), a = b + offset(code), in the lower triangle:
  // a > b (any r, s; r = s for the ±2 neighbours) or a = b with r ≥ s.
  Eigen::Index
  entry (int b, int code, int r, int s) const
  {
    const Eigen::Index c0 = colStart (b, s);
    if (code == self_code)
      return (c0 + r - s);
    const Eigen::Index l = local[static_cast<std::size_t> (b) * detail::kTpsCodes + code];
    return (c0 + 3 - s + l + ((code < 27) ? r : 0));
  }
};

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::performProcessing (PointCloud& output)
{
  auto fail = [&output, this] () {
    resetState ();
    output.width = output.height = 0;
    output.clear ();
  };
  WarpSystem sys;
  if (!collectInputs (sys) || !prepareTargetTree () || !buildGrid (sys)) {
    fail ();
    return;
  }
  countMatrixEntries (sys);
  buildSparsityPattern (sys);
  assembleRegularizer (sys);
  assembleBoundaryTerm (sys);
  assembleTikhonovTerm (sys);
  // What every iteration starts from; the data term is added to a copy.
  const double* values = sys.A.valuePtr ();
  sys.values_base.assign (values, values + sys.nnz);
  computeSourceStencils (sys);

  WarpIterations st;
  runIterations (sys, st);
  displacement_ = st.u;
  fillResult (sys, st);
  writeOutput (output);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
bool
TpsWarper<PointT, PointTargetT>::collectInputs (WarpSystem& sys) const
{
  const char* cls = getClassName ().c_str ();
  const PointCloud& input = *input_;
  const pcl::Indices& indices = *indices_;
  std::vector<Eigen::Vector3d>& src = sys.src;
  src.reserve (indices.size ());
  for (const auto& idx : indices)
    if (pcl::isFinite (input[idx]))
      src.emplace_back (input[idx].getVector3fMap ().template cast<double> ());
  if (src.empty ()) {
    PCL_ERROR ("[pcl_subsym::%s::process] The input cloud has no finite point.\n", cls);
    return (false);
  }
  std::vector<Eigen::Index> valid_corr;
  for (Eigen::Index i = 0; i < corr_source_.cols (); ++i)
    if (corr_source_.col (i).allFinite () && corr_target_.col (i).allFinite ())
      valid_corr.push_back (i);
  if (valid_corr.empty ()) {
    PCL_ERROR ("[pcl_subsym::%s::process] No correspondence is finite.\n", cls);
    return (false);
  }
  const Eigen::Index K = static_cast<Eigen::Index> (valid_corr.size ());
  sys.K = K;
  sys.cx.resize (3, K);
  sys.cf.resize (3, K);
  for (Eigen::Index i = 0; i < K; ++i) {
    sys.cx.col (i) = corr_source_.col (valid_corr[i]);
    sys.cf.col (i) = corr_target_.col (valid_corr[i]);
  }
  return (true);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
bool
TpsWarper<PointT, PointTargetT>::prepareTargetTree ()
{
  const char* cls = getClassName ().c_str ();
  if (!tree_) {
    tree_ = makeSearchKdTree<PointTargetT> (false);
    force_no_recompute_ = false;
    tree_dirty_ = true;
  }
  if (tree_dirty_ && !force_no_recompute_) {
    auto valid = std::make_shared<pcl::Indices> ();
    valid->reserve (target_->size ());
    for (std::size_t i = 0; i < target_->size (); ++i) {
      const PointTargetT& q = (*target_)[i];
      if (pcl::isFinite (q) && std::isfinite (q.normal_x) && std::isfinite (q.normal_y) && std::isfinite (q.normal_z))
        valid->push_back (static_cast<pcl::index_t> (i));
    }
    if (valid->empty ()) {
      PCL_ERROR ("[pcl_subsym::%s::process] The target has no finite point with a finite normal.\n", cls);
      return (false);
    }
    tree_->setInputCloud (target_, valid);
  }
  tree_dirty_ = false;
  if (!tree_->getInputCloud ()) {
    PCL_ERROR ("[pcl_subsym::%s::process] The target search method has no input cloud.\n", cls);
    return (false);
  }
  return (true);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
bool
TpsWarper<PointT, PointTargetT>::buildGrid (WarpSystem& sys)
{
  const char* cls = getClassName ().c_str ();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant (std::numeric_limits<double>::infinity ());
  Eigen::Vector3d hi = -lo;
  for (const auto& p : sys.src) {
    lo = lo.cwiseMin (p);
    hi = hi.cwiseMax (p);
  }
  for (Eigen::Index i = 0; i < sys.K; ++i) {
    lo = lo.cwiseMin (sys.cx.col (i));
    hi = hi.cwiseMax (sys.cx.col (i));
  }
  const Eigen::Vector3d ext = hi - lo;
  const double ell = ext.norm ();
  const double h = (cell_size_ > 0.0) ? cell_size_ : ext.maxCoeff () / grid_resolution_;
  if (!(ell > 0.0) || !(h > 0.0) || !std::isfinite (ell)) {
    PCL_ERROR ("[pcl_subsym::%s::process] The source and correspondence points span no volume.\n", cls);
    return (false);
  }
  std::int64_t n_nodes = 1;
  Eigen::Vector3i dims;
  Eigen::Vector3d origin;
  for (int a = 0; a < 3; ++a) {
    const double cells_inner = std::max (0.0, std::ceil (ext[a] / h - 1e-9));
    const double cells = cells_inner + 2.0; // one margin cell on each side
    if (cells + 1.0 > static_cast<double> (detail::kTpsMaxGridNodes)) {
      n_nodes = detail::kTpsMaxGridNodes + 1;
      break;
    }
    dims[a] = static_cast<int> (cells) + 1;
    origin[a] = lo[a] - 0.5 * (cells * h - ext[a]);
    n_nodes *= dims[a];
  }
  if (n_nodes > detail::kTpsMaxGridNodes) {
    PCL_ERROR ("[pcl_subsym::%s::process] The grid would have more than %ld nodes; increase the "
               "cell size (is %g).\n",
               cls, static_cast<long> (detail::kTpsMaxGridNodes), h);
    return (false);
  }
  origin_ = origin;
  h_ = h;
  dims_ = dims;
  sys.ell = ell;
  sys.h = h;
  sys.n_nodes = n_nodes;
  sys.nx = dims[0];
  sys.ny = dims[1];
  sys.nz = dims[2];
  sys.N = static_cast<int> (n_nodes);
  sys.n3 = 3 * static_cast<Eigen::Index> (sys.N);
  sys.tau = (max_corr_dist_ > 0.0) ? max_corr_dist_ : detail::kTpsAutoTruncation * ell;
  return (true);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::countMatrixEntries (WarpSystem& sys) const
{
  // Lower triangle only. Column 3b + s holds the rows 3b + s … 3b + 2 of node b itself,
  // then, for every neighbour a > b in increasing order, the rows 3a, 3a+1, 3a+2
  // (3 × 3 × 3 neighbours) or 3a + s (±2 along an axis). The lexicographic order of the
  // offsets (dz, dy, dx) is the order of the linear node indices.
  const int nx = sys.nx, ny = sys.ny, nz = sys.nz;
  const int N = sys.N;
  sys.local.assign (static_cast<std::size_t> (N) * detail::kTpsCodes, -1);
  sys.count.assign (N, 0); // entries of the neighbours a > b in each column of b
  sys.node_start.assign (static_cast<std::size_t> (N) + 1, 0);
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const int b = i + nx * (j + ny * k);
        int pos = 0;
        for (int dz = 0; dz <= 2; ++dz)
          for (int dy = -2; dy <= 2; ++dy)
            for (int dx = -2; dx <= 2; ++dx) {
              const int code = detail::tpsOffsetCode (dx, dy, dz);
              if (code < 0 || !detail::tpsFollows (dx, dy, dz) || i + dx < 0 || i + dx >= nx || j + dy < 0 ||
                  j + dy >= ny || k + dz >= nz)
                continue;
              sys.local[static_cast<std::size_t> (b) * detail::kTpsCodes + code] = pos;
              pos += (code < 27) ? 3 : 1;
            }
        sys.count[b] = pos;
        sys.node_start[b + 1] = sys.node_start[b] + 3 * pos + 6;
      }
  sys.nnz = sys.node_start[N];
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::buildSparsityPattern (WarpSystem& sys) const
{
  const int nx = sys.nx, ny = sys.ny, nz = sys.nz;
  const Eigen::Index n3 = sys.n3;
  const Eigen::Index nnz = sys.nnz;
  typename WarpSystem::SpMat& A = sys.A;
  A.resize (n3, n3);
  A.resizeNonZeros (nnz);
  {
    int* outer = A.outerIndexPtr ();
    int* inner = A.innerIndexPtr ();
    for (int k = 0; k < nz; ++k)
      for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
          const int b = i + nx * (j + ny * k);
          for (int s = 0; s < 3; ++s) {
            Eigen::Index pos = sys.colStart (b, s);
            outer[3 * b + s] = static_cast<int> (pos);
            for (int r = s; r < 3; ++r)
              inner[pos++] = 3 * b + r;
            for (int dz = 0; dz <= 2; ++dz)
              for (int dy = -2; dy <= 2; ++dy)
                for (int dx = -2; dx <= 2; ++dx) {
                  const int code = detail::tpsOffsetCode (dx, dy, dz);
                  if (code < 0 || !detail::tpsFollows (dx, dy, dz) || i + dx < 0 || i + dx >= nx || j + dy < 0 ||
                      j + dy >= ny || k + dz >= nz)
                    continue;
                  const int a = (i + dx) + nx * ((j + dy) + ny * (k + dz));
                  if (code < 27) {
                    inner[pos++] = 3 * a;
                    inner[pos++] = 3 * a + 1;
                    inner[pos++] = 3 * a + 2;
                  }
                  else
                    inner[pos++] = 3 * a + s;
                }
          }
        }
    outer[n3] = static_cast<int> (nnz);
  }
  double* values = A.valuePtr ();
  std::fill (values, values + nnz, 0.0);
  for (int c = 0; c < 8; ++c)
    for (int d = 0; d < 8; ++d)
      sys.corner_code[c][d] =
          detail::tpsBlockCode ((c & 1) - (d & 1), ((c >> 1) & 1) - ((d >> 1) & 1), ((c >> 2) & 1) - ((d >> 2) & 1));
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::assembleRegularizer (WarpSystem& sys) const
{
  // λ_r ℓ² Σ_kinds w_kind / (M_kind h⁴) Σ_stencils (Σ c_p u_p)², for each component.
  const int nx = sys.nx, ny = sys.ny, nz = sys.nz;
  const std::int64_t n_nodes = sys.n_nodes;
  const double ell = sys.ell, h = sys.h;
  double* values = sys.A.valuePtr ();
  struct Node
  {
    int i, j, k;
    double c;
  };
  auto add_stencil = [&] (const Node* st, int n, double weight) {
    for (int p = 0; p < n; ++p)
      for (int q = 0; q < n; ++q) {
        const int a = st[p].i + nx * (st[p].j + ny * st[p].k);
        const int b = st[q].i + nx * (st[q].j + ny * st[q].k);
        if (a < b)
          continue; // the upper triangle is implied
        const int code = detail::tpsOffsetCode (st[p].i - st[q].i, st[p].j - st[q].j, st[p].k - st[q].k);
        const double v = weight * st[p].c * st[q].c;
        for (int s = 0; s < 3; ++s)
          values[sys.entry (b, code, s, s)] += v;
      }
  };
  const double scale = lambda_r_ * ell * ell / (h * h * h * h);
  const int dim[3] = {nx, ny, nz};
  // Pure second differences along axis a.
  for (int a = 0; a < 3; ++a) {
    if (dim[a] < 3)
      continue;
    const double m = static_cast<double> (n_nodes) / dim[a] * (dim[a] - 2);
    const double w = scale / m;
    for (int k = 0; k < nz; ++k)
      for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
          int c[3] = {i, j, k};
          if (c[a] < 1 || c[a] > dim[a] - 2)
            continue;
          Node st[3];
          for (int q = 0; q < 3; ++q) {
            int e[3] = {i, j, k};
            e[a] += q - 1;
            st[q] = Node{e[0], e[1], e[2], q == 1 ? -2.0 : 1.0};
          }
          add_stencil (st, 3, w);
        }
  }
  // Mixed differences in the plane of axes (a, b), at the face centres, counted twice.
  for (int a = 0; a < 3; ++a)
    for (int b = a + 1; b < 3; ++b) {
      const double m = static_cast<double> (n_nodes) / (dim[a] * dim[b]) * (dim[a] - 1) * (dim[b] - 1);
      const double w = 2.0 * scale / m;
      for (int k = 0; k < nz; ++k)
        for (int j = 0; j < ny; ++j)
          for (int i = 0; i < nx; ++i) {
            int c[3] = {i, j, k};
            if (c[a] > dim[a] - 2 || c[b] > dim[b] - 2)
              continue;
            Node st[4];
            for (int q = 0; q < 4; ++q) {
              int e[3] = {i, j, k};
              e[a] += q & 1;
              e[b] += (q >> 1) & 1;
              st[q] = Node{e[0], e[1], e[2], (q == 0 || q == 3) ? 1.0 : -1.0};
            }
            add_stencil (st, 4, w);
          }
    }
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::assembleBoundaryTerm (WarpSystem& sys) const
{
  const Eigen::Index K = sys.K;
  const double ell = sys.ell;
  double* values = sys.A.valuePtr ();
  Eigen::VectorXd& rhs_base = sys.rhs_base;
  rhs_base = Eigen::VectorXd::Zero (sys.n3);
  const double alpha = lambda_b_ / (static_cast<double> (K) * ell * ell);
  int nodes[8];
  double w[8];
  Eigen::Vector3d t;
  for (Eigen::Index i = 0; i < K; ++i) {
    stencil (sys.cx.col (i), nodes, w, t);
    const Eigen::Vector3d r = sys.cf.col (i) - sys.cx.col (i);
    for (int c = 0; c < 8; ++c) {
      rhs_base.template segment<3> (3 * static_cast<Eigen::Index> (nodes[c])) += alpha * w[c] * r;
      for (int d = 0; d < 8; ++d) {
        if (nodes[c] < nodes[d])
          continue;
        const double v = alpha * w[c] * w[d];
        for (int s = 0; s < 3; ++s)
          values[sys.entry (nodes[d], sys.corner_code[c][d], s, s)] += v;
      }
    }
  }
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::assembleTikhonovTerm (WarpSystem& sys) const
{
  const int nx = sys.nx, ny = sys.ny, nz = sys.nz;
  const int N = sys.N;
  const double ell = sys.ell, h = sys.h;
  double* values = sys.A.valuePtr ();
  Eigen::Matrix3d aff_A;
  Eigen::Vector3d aff_t;
  detail::fitTpsAffine (sys.cx, sys.cf, aff_A, aff_t);
  Eigen::VectorXd& u0 = sys.u0;
  u0.resize (sys.n3);
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const Eigen::Vector3d g = origin_ + h * Eigen::Vector3d (i, j, k);
        u0.template segment<3> (3 * static_cast<Eigen::Index> (i + nx * (j + ny * k))) = aff_A * g + aff_t - g;
      }
  const double eps = detail::kTpsTikhonov * std::max (lambda_b_, lambda_d_) / (static_cast<double> (N) * ell * ell);
  // Keep the system definite even for λ_b = λ_d = 0.
  const double alpha = (eps > 0.0) ? eps : detail::kTpsTikhonov / (static_cast<double> (N) * ell * ell);
  for (int b = 0; b < N; ++b)
    for (int s = 0; s < 3; ++s)
      values[sys.entry (b, WarpSystem::self_code, s, s)] += alpha;
  sys.rhs_base += alpha * u0;
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::computeSourceStencils (WarpSystem& sys) const
{
  const std::size_t n_src = sys.src.size ();
  sys.src_nodes.resize (n_src);
  sys.src_w.resize (n_src);
  Eigen::Vector3d t;
  for (std::size_t j = 0; j < n_src; ++j)
    stencil (sys.src[j], sys.src_nodes[j].data (), sys.src_w[j].data (), t);
  sys.warped.resize (n_src);
  sys.nn_index.resize (n_src);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::findClosestPoints (WarpSystem& sys, const Eigen::VectorXd& u) const
{
  const std::size_t n_src = sys.src.size ();
  std::vector<Eigen::Vector3d>& warped = sys.warped;
  std::vector<int>& nn_index = sys.nn_index;
  for (std::size_t j = 0; j < n_src; ++j) {
    Eigen::Vector3d p = sys.src[j];
    for (int c = 0; c < 8; ++c)
      p += sys.src_w[j][c] * u.template segment<3> (3 * static_cast<Eigen::Index> (sys.src_nodes[j][c]));
    warped[j] = p;
  }
  const std::ptrdiff_t n = static_cast<std::ptrdiff_t> (n_src);
  const TargetTree& tree = *tree_;
  pcl::Indices k_idx (1);
  std::vector<float> k_d2 (1);
#pragma omp parallel for default(none) shared(tree, n, warped, nn_index) firstprivate(k_idx, k_d2)                     \
    schedule(static, 512) num_threads(threads_)
  for (std::ptrdiff_t j = 0; j < n; ++j) {
    PointTargetT q;
    q.x = static_cast<float> (warped[j][0]);
    q.y = static_cast<float> (warped[j][1]);
    q.z = static_cast<float> (warped[j][2]);
    if (!pcl::isFinite (q) || tree.nearestKSearch (q, 1, k_idx, k_d2) < 1)
      nn_index[j] = -1;
    else
      nn_index[j] = static_cast<int> (k_idx[0]);
  }
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
bool
TpsWarper<PointT, PointTargetT>::closestTargetOf (const WarpSystem& sys, std::size_t j, Eigen::Vector3d& q,
                                                  Eigen::Vector3d& n) const
{
  const TargetCloud& target = *target_;
  const int nn = sys.nn_index[j];
  if (nn < 0 || static_cast<std::size_t> (nn) >= target.size ())
    return (false);
  const PointTargetT& pt = target[static_cast<std::size_t> (nn)];
  q = pt.getVector3fMap ().template cast<double> ();
  n = Eigen::Vector3d (pt.normal_x, pt.normal_y, pt.normal_z);
  const double n_norm = n.norm ();
  if (!q.allFinite () || !(n_norm > 0.0) || !std::isfinite (n_norm) || (q - sys.warped[j]).norm () > sys.tau)
    return (false);
  n /= n_norm;
  return (true);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::assembleDataTerm (WarpSystem& sys, double lambda_d, Eigen::VectorXd& rhs) const
{
  const std::size_t n_src = sys.src.size ();
  const double ell = sys.ell;
  double* values = sys.A.valuePtr ();
  const double alpha = lambda_d / (static_cast<double> (n_src) * ell * ell);
  Eigen::Vector3d q, n;
  for (std::size_t j = 0; j < n_src; ++j) {
    if (!closestTargetOf (sys, j, q, n))
      continue;
    const double r0 = n.dot (q - sys.src[j]);
    const Eigen::Matrix3d nn = alpha * n * n.transpose ();
    const int* nodes = sys.src_nodes[j].data ();
    const double* w = sys.src_w[j].data ();
    for (int c = 0; c < 8; ++c) {
      rhs.template segment<3> (3 * static_cast<Eigen::Index> (nodes[c])) += (alpha * w[c] * r0) * n;
      for (int d = 0; d < 8; ++d) {
        const int b = nodes[d];
        if (nodes[c] < b)
          continue; // the upper triangle is implied
        const double wcd = w[c] * w[d];
        if (c == d) {
          for (int s = 0; s < 3; ++s)
            for (int r = s; r < 3; ++r)
              values[sys.entry (b, WarpSystem::self_code, r, s)] += wcd * nn (r, s);
        }
        else {
          for (int s = 0; s < 3; ++s) {
            const Eigen::Index col0 = sys.entry (b, sys.corner_code[c][d], 0, s);
            for (int r = 0; r < 3; ++r)
              values[col0 + r] += wcd * nn (r, s);
          }
        }
      }
    }
  }
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
Eigen::VectorXd
TpsWarper<PointT, PointTargetT>::solveIncrement (WarpSystem& sys, const Eigen::VectorXd& rhs, WarpIterations& st) const
{
  // Increment form A δ = b − A u, stopped at ‖b − A u‖ ≤ tol · r_ref with r_ref the
  // residual of the affine fit d₀ (floored at 1e-8 ‖b‖, above rounding noise): the
  // criterion ignores the (exactly represented) affine part of the warp, so a far
  // translation or a large rotation does not loosen it.
  const typename WarpSystem::SpMat& A = sys.A;
  const Eigen::VectorXd& u = st.u;
  const Eigen::VectorXd r = rhs - A.template selfadjointView<Eigen::Lower> () * u;
  const double r_norm = r.norm ();
  const double r_ref =
      std::max ((rhs - A.template selfadjointView<Eigen::Lower> () * sys.u0).norm (), 1e-8 * rhs.norm ());
  Eigen::VectorXd u_new = u;
  int its = 0;
  if (r_norm > cg_tolerance_ * r_ref) {
    sys.cg.setTolerance (cg_tolerance_ * r_ref / r_norm);
    sys.cg.compute (A);
    u_new += sys.cg.solve (r);
    its = static_cast<int> (sys.cg.iterations ());
    st.cg_ok = (sys.cg.info () == Eigen::Success);
  }
  else
    st.cg_ok = true;
  st.cg_iterations += its;
  return (u_new);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
double
TpsWarper<PointT, PointTargetT>::largestNodeChange (const WarpSystem& sys, const Eigen::VectorXd& u_new,
                                                    const Eigen::VectorXd& u) const
{
  double last_change = 0.0;
  for (int b = 0; b < sys.N; ++b)
    last_change = std::max (last_change, (u_new.template segment<3> (3 * static_cast<Eigen::Index> (b)) -
                                          u.template segment<3> (3 * static_cast<Eigen::Index> (b)))
                                             .norm ());
  return (last_change);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
bool
TpsWarper<PointT, PointTargetT>::outerConverged (const WarpSystem& sys, double frac, double last_change) const
{
  // Without a data term the first solve is already the global optimum.
  if (!(lambda_d_ > 0.0))
    return (true);
  return (frac >= 1.0 && last_change <= convergence_threshold_ * sys.h);
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::runIterations (WarpSystem& sys, WarpIterations& st) const
{
  sys.cg.setMaxIterations (cg_max_iterations_);
  st.u = sys.u0;
  Eigen::VectorXd rhs (sys.n3);
  const int ramp = std::max (1, (max_iterations_ - 1) / 2);
  for (int it = 0; it < max_iterations_; ++it) {
    const double frac = (it == 0) ? 0.0 : std::min (1.0, static_cast<double> (it) / ramp);
    const double lambda_d = lambda_d_ * frac;
    if (it > 0 && !(lambda_d > 0.0))
      break;
    std::copy (sys.values_base.begin (), sys.values_base.end (), sys.A.valuePtr ());
    rhs = sys.rhs_base;
    if (lambda_d > 0.0) {
      findClosestPoints (sys, st.u);
      assembleDataTerm (sys, lambda_d, rhs);
    }
    Eigen::VectorXd u_new = solveIncrement (sys, rhs, st);
    st.last_change = largestNodeChange (sys, u_new, st.u);
    st.u.swap (u_new);
    st.iterations = it + 1;
    if (outerConverged (sys, frac, st.last_change)) {
      st.outer_converged = true;
      break;
    }
  }
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::fillResult (WarpSystem& sys, const WarpIterations& st)
{
  const Eigen::Index K = sys.K;
  const std::size_t n_src = sys.src.size ();
  result_.iterations = st.iterations;
  result_.cg_iterations = st.cg_iterations;
  result_.converged = st.outer_converged && st.cg_ok;
  result_.num_correspondences = static_cast<int> (K);
  result_.cell_size = sys.h;
  result_.grid_size = dims_;
  result_.max_correspondence_distance = sys.tau;
  result_.last_change = st.last_change;
  {
    double sum = 0.0;
    for (Eigen::Index i = 0; i < K; ++i)
      sum += (warpPoint (sys.cx.col (i)) - sys.cf.col (i)).squaredNorm ();
    result_.boundary_rms = std::sqrt (sum / static_cast<double> (K));
  }
  {
    findClosestPoints (sys, st.u);
    double sum = 0.0;
    std::size_t inliers = 0;
    Eigen::Vector3d q, n;
    for (std::size_t j = 0; j < n_src; ++j) {
      if (!closestTargetOf (sys, j, q, n))
        continue;
      const double r = n.dot (sys.warped[j] - q);
      sum += r * r;
      ++inliers;
    }
    result_.data_rms = inliers > 0 ? std::sqrt (sum / static_cast<double> (inliers)) : 0.0;
    result_.data_inlier_fraction = static_cast<double> (inliers) / static_cast<double> (n_src);
  }
}

//////////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointTargetT>
void
TpsWarper<PointT, PointTargetT>::writeOutput (PointCloud& output) const
{
  const PointCloud& input = *input_;
  output = input;
  output.header = input.header;
  bool dense = true;
  for (auto& pt : output.points) {
    if (!pcl::isFinite (pt)) {
      dense = false;
      continue;
    }
    const Eigen::Vector3d p = pt.getVector3fMap ().template cast<double> ();
    const Eigen::Vector3d fp = warpPoint (p);
    pt.x = static_cast<float> (fp[0]);
    pt.y = static_cast<float> (fp[1]);
    pt.z = static_cast<float> (fp[2]);
    if constexpr (pcl::traits::has_normal_v<PointT>) {
      const Eigen::Vector3d n (pt.normal_x, pt.normal_y, pt.normal_z);
      if (n.allFinite ()) {
        const Eigen::Matrix3d J = warpJacobian (p);
        Eigen::Vector3d m = J.inverse ().transpose () * n;
        const double m_norm = m.norm ();
        const double n_norm = n.norm ();
        m = (m_norm > 0.0 && std::isfinite (m_norm))
                ? Eigen::Vector3d (m * (n_norm / m_norm))
                : Eigen::Vector3d::Constant (std::numeric_limits<double>::quiet_NaN ());
        pt.normal_x = static_cast<float> (m[0]);
        pt.normal_y = static_cast<float> (m[1]);
        pt.normal_z = static_cast<float> (m[2]);
      }
    }
  }
  output.is_dense = dense && input.is_dense;
}

} // namespace pcl_subsym

#define PCL_SUBSYM_INSTANTIATE_TpsWarper(T, TT) template class pcl_subsym::TpsWarper<T, TT>;
