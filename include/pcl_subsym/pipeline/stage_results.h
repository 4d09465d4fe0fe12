/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * What each of the pipeline's stages returns. Every stage returns a result of its own,
 * and later stages read earlier results without changing them:
 *
 *   Features          computeFeatures     curvature, crease lines, the feature graph (2–4)
 *   DiscreteDetection detectSymmetries    groups of graph matches, the discrete subspace
 *                                         models and the refined partial matches (5–7)
 *   DenseDetection    computeDense        the instances' dense regions, their
 *                                         correspondences and the dense models (8–9)
 *   Labels            labelPoints         one row per row of the input file (labels.pcd)
 *
 * A DenseInstance is its DiscreteInstance (copied, renumbered where the dense stage
 * dropped groups or duplicates) with the dense fields added; a DenseGroup likewise keeps
 * its discrete group's model. The discrete result therefore never carries a dense field,
 * and the dense one always has them: no flag says which stage ran.
 */
#pragma once

#include <pcl_subsym/features/feature_graph.h>
#include <pcl_subsym/matching/graph_matching.h>
#include <pcl_subsym/point_types.h>
#include <pcl_subsym/subspace/subspace_model.h>

#include <pcl/PointIndices.h>
#include <pcl/point_cloud.h>

#include <Eigen/Core>

#include <cstddef>
#include <cstdint>
#include <map>
#include <vector>

namespace pcl_subsym
{

/** \brief What the feature stages (2–4) produce. */
struct Features
{
  /** \brief Signed curvature per analysis point (NaN where the fit failed). */
  pcl::PointCloud<SignedCurvature>::Ptr curvature;
  /** \brief The thinned crease lines (analysis-cloud indices) and their kinds. */
  std::vector<pcl::PointIndices> lines;
  std::vector<int> line_kinds;
  /** \brief The thinned points as a graph (input of the feature graph). */
  CreaseSkeleton::ConstPtr skeleton;
  /** \brief The feature graph. */
  FeatureGraph graph;
  /** \brief Absolute values in force: fit radius, |kmax| threshold, graph radius,
    * minimum edge length. */
  double curvature_radius = 0.0;
  double crease_threshold = 0.0;
  double neighbour_radius = 0.0;
  double min_edge_length = 0.0;
  /** \brief How unoriented the input normals look (normalSignDisagreement: about 0 when
    * consistent, 0.5 for random signs); above unoriented_normals_threshold the crease
    * signs, and so the groups, are unreliable. */
  double normal_sign_disagreement = 0.0;
  static constexpr double unoriented_normals_threshold = 0.2;
  bool
  normalsLookUnoriented () const
  {
    return (normal_sign_disagreement > unoriented_normals_threshold);
  }
};

/** \brief One instance of a group as the detection stages (5–7) leave it. */
struct DiscreteInstance
{
  /** \brief Position in its group's instance list (the reference, the graph match's
    * source, is 0). */
  int id = 0;
  /** \brief Label, unique over the whole detection, starting at 1 (labels.pcd). */
  int label = 0;
  /** \brief -1 for the reference, else the index in GraphMatchGroup::instances;
    * kModelPlacement for an instance found by placing the group's model (no graph match). */
  int graph_instance = -1;
  static constexpr int kModelPlacement = -2;
  /** \brief The feature-graph edges of the instance: its graph match's target edges (the
    * source subgraph for the reference), or the edges a model placement covers (sorted). */
  std::vector<int> graph_edges;
  /** \brief In the group's discrete model (stages 6–7): rigid T (model frame → input
    * frame) with the instance ≈ T (b0 + B β), the coefficients β (size = the group's
    * dimension), and the Mahalanobis distance (σ²I added): of the example for complete
    * instances, of the observed fitted shape for refined partial ones. */
  Eigen::Matrix4d transform = Eigen::Matrix4d::Identity ();
  Eigen::VectorXd coefficients;
  double mahalanobis = 0.0;
  /** \brief True when the graph match covered the whole reference subgraph; false for
    * partial matches kept by the refinement and for model placements. */
  bool complete = true;
  /** \brief Refinement only (partial instances): fraction of the model's samples with a
    * crease point within the truncation distance, ICP iterations, convergence. */
  double fitness = 1.0;
  int iterations = 0;
  bool converged = true;
  /** \brief Analysis-cloud indices of the crease points of the matched edges (their
    * polylines, nodes included; sorted, unique). */
  std::vector<int> crease_indices;
  /** \brief The matched crease polylines' positions (all points of the matched edges;
    * kept for inspection). */
  std::vector<Eigen::Vector3f> crease_positions;
  /** \brief Arc-length samples of this instance, 3×n, column j corresponding to column
    * j of every other instance of the group (NaN columns where a partial match does not
    * cover the reference). */
  Eigen::Matrix3Xd samples;
};

/** \brief What the detection stages know of a group besides its instances: the discrete
  * subspace model and how the group was found. */
struct DiscreteGroupModel
{
  /** \brief Position in its detection's groups. */
  int id = 0;
  /** \brief Dimension d of the discrete model (kept PCA modes). */
  int dimension = 0;
  /** \brief The discrete model's kept eigenvalues λ_1 ≥ … ≥ λ_d (variances in R^{3n}). */
  Eigen::VectorXd eigenvalues;
  /** \brief All its PCA eigenvalues before the 10 % threshold (for inspection). */
  Eigen::VectorXd all_eigenvalues;
  /** \brief The model of the complete instances' arc-length samples. */
  SubspaceModel::Ptr model;
  /** \brief σ in use (absolute, R^{3n} norm) = max(floor, estimate): the floor
    * subspace.sigma × |b0|, the estimate the complete examples' RMS residual outside the
    * kept modes. */
  double sigma = 0.0;
  double sigma_floor = 0.0;
  double sigma_estimate = 0.0;
  /** \brief Symmetries of the reference subgraph found (the identity counted), and
    * instances whose match was composed with one of them (see detectSymmetries). */
  int symmetries = 1;
  int rematched = 0;
  /** \brief Partial matches tested by the refinement, and rejected by it. */
  int partial_tested = 0;
  int partial_rejected = 0;
  /** \brief Instances found by placing the model at unexplained graph corners (the
    * last ones in instances). */
  int placed = 0;
  /** \brief The graph match the group came from. */
  GraphMatchGroup match;
};

/** \brief One symmetry group of the discrete detection. */
struct DiscreteGroup : DiscreteGroupModel
{
  /** \brief The reference (the graph match's source) first, then the complete
    * instances, then the partial ones kept by the refinement, then the placements. */
  std::vector<DiscreteInstance> instances;
};

/** \brief What the detection stages (5–7) produce. */
struct DiscreteDetection
{
  std::vector<DiscreteGroup> groups;
  /** \brief Counters of the graph matching. */
  GraphMatchingStatistics matching;
  /** \brief Graph-matching groups dropped for fewer than 2 complete instances with
    * finite samples. */
  int groups_dropped = 0;
  /** \brief Absolute value in force: the refinement's truncation distance. */
  double truncation_distance = 0.0;
};

/** \brief One instance of the dense detection: the discrete instance it came from (id
  * and label renumbered where the dense stage dropped groups or duplicates; its discrete
  * T, β and distance as they were) and what the dense stages (8–9) found for it. */
struct DenseInstance : DiscreteInstance
{
  DenseInstance () = default;
  explicit DenseInstance (const DiscreteInstance& discrete) : DiscreteInstance (discrete) {}

  /** \brief Dense region (stage 8): the analysis-cloud indices this instance owns,
    * ascending. */
  std::vector<int> dense_indices;
  /** \brief Per dense point: the analysis index of the reference point it corresponds
    * to (the reference's own index for the reference; -1 where no warp exists). */
  std::vector<int> dense_reference;
  /** \brief Per dense point: the point of the reference instance it corresponds to
    * (analysis frame), between the reference's points: from the nearest warped reference
    * point, one Newton step of inverting the warp, in the reference's tangent plane (the
    * reference's own positions for the reference; NaN where no warp exists). */
  std::vector<Eigen::Vector3f> dense_uvw;
  /** \brief The warp of the reference onto this instance (not for the reference):
    * boundary RMS (absolute), data RMS (absolute), fraction of warped reference points with
    * a target point within the truncation distance, outer iterations. */
  double warp_boundary_rms = 0.0;
  double warp_data_rms = 0.0;
  double warp_inlier_fraction = 1.0;
  int warp_iterations = 0;
  /** \brief T, β and the Mahalanobis distance in the group's dense model (stage 9), of
    * the instance's warped reference region; set (dense_fit) when the group has a dense
    * model and the instance a warp. */
  bool dense_fit = false;
  Eigen::Matrix4d dense_transform = Eigen::Matrix4d::Identity ();
  Eigen::VectorXd dense_coefficients;
  double dense_mahalanobis = 0.0;

  /** \brief T, β and the Mahalanobis distance in the group's final model: the dense one
    * where dense_fit, else the discrete one (what report.json gives). */
  const Eigen::Matrix4d&
  modelTransform () const
  {
    return dense_fit ? dense_transform : transform;
  }
  const Eigen::VectorXd&
  modelCoefficients () const
  {
    return dense_fit ? dense_coefficients : coefficients;
  }
  double
  modelMahalanobis () const
  {
    return dense_fit ? dense_mahalanobis : mahalanobis;
  }
};

/** \brief One symmetry group of the dense detection: its discrete group's model, its
  * instances with their dense fields, and the dense model. */
struct DenseGroup : DiscreteGroupModel
{
  DenseGroup () = default;
  explicit DenseGroup (const DiscreteGroup& discrete)
    : DiscreteGroupModel (discrete), instances (discrete.instances.begin (), discrete.instances.end ())
  {}

  /** \brief Id of the reference instance, whose region is warped onto the others: the
    * complete instance nearest to the discrete model's mean (computeDense). */
  int reference_instance = 0;
  /** \brief In the discrete group's order, less the duplicates the dense stage dropped. */
  std::vector<DenseInstance> instances;
  /** \brief The dense subspace model S = {S1, f2(S1), …} (stage 9; null when the group
    * has fewer than 2 complete instances with warps): the reference region's points and
    * their warps onto the complete instances, its dimension, kept and all eigenvalues,
    * and σ. */
  SubspaceModel::Ptr dense_model;
  int dense_dimension = 0;
  Eigen::VectorXd dense_eigenvalues;
  Eigen::VectorXd dense_all_eigenvalues;
  double dense_sigma = 0.0;

  /** \brief The dimension of the group's final model: the dense one where built, else
    * the discrete one (what report.json calls "dimension"). */
  int
  modelDimension () const
  {
    return dense_model ? dense_dimension : dimension;
  }
  /** \brief The kept eigenvalues of the same model. */
  const Eigen::VectorXd&
  modelEigenvalues () const
  {
    return dense_model ? dense_eigenvalues : eigenvalues;
  }
  /** \brief All PCA eigenvalues of the same model. */
  const Eigen::VectorXd&
  modelAllEigenvalues () const
  {
    return dense_model ? dense_all_eigenvalues : all_eigenvalues;
  }
};

/** \brief What the dense stages (8–9) produce. */
struct DenseDetection
{
  std::vector<DenseGroup> groups;
  /** \brief Groups dropped as parts of an earlier group's pattern (most of their
    * instances inside that group's instances; dense.drop_nested). */
  int groups_nested = 0;
  /** \brief Absolute value in force: the margin of the regions' prisms. */
  double region_margin = 0.0;
};

/** \brief The per-point labels: one row per row of the input file, in file order
  * (labels.pcd). */
using Labels = pcl::PointCloud<PointInstanceLabel>;

/** \brief The rows of labels per instance label; rows of no instance (label 0) are not
  * counted. */
std::map<std::uint32_t, std::size_t>
countLabelledRows (const Labels& labels);

} // namespace pcl_subsym
