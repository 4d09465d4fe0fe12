/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The orchestrating class: runs the stages of the paper in order with the values of a
 * Parameters set resolved against the input's scale, timing each stage. Every stage is
 * also usable alone through its own class; this is the one place where the tools'
 * scale-relative parameters become those classes' absolute settings.
 *
 * Stages: features (2–4), detection (5–7: graph matching, discrete subspace model,
 * discrete refinement), dense correspondences and the dense model (8–9), and the
 * per-point labels of labels.pcd.
 */
#pragma once

#include <pcl_subsym/error.h>
#include <pcl_subsym/features/feature_graph.h>
#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/io/seeds_io.h>
#include <pcl_subsym/matching/graph_matching.h>
#include <pcl_subsym/pipeline/parameters.h>
#include <pcl_subsym/point_types.h>
#include <pcl_subsym/subspace/subspace_model.h>

#include <pcl/PointIndices.h>

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace pcl_subsym
{

/** \brief Wall time per stage, in the order the stages ran (seconds). */
using StageTimings = std::vector<std::pair<std::string, double>>;

/** \brief What the feature stages (2–4) produce. */
struct FeatureResult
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

/** \brief One detected instance of a group (stages 5–7). */
struct DetectedInstance
{
  /** \brief Position in its group's instance list (the reference is 0). */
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
    * instances, of the observed fitted shape for refined partial ones. The dense stages
    * leave them as they are. */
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
  /** \brief Dense region (stage 8): the analysis-cloud indices this instance owns,
    * ascending (set by Pipeline::computeDense). */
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
  /** \brief The same three in the group's dense model (stage 9), of the instance's warped
    * reference region; set (dense_fit) when the group has a dense model and the instance
    * a warp. */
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

/** \brief One symmetry group: a discrete subspace model and its instances. */
struct DetectedGroup
{
  /** \brief Position in DetectionResult::groups. */
  int id = 0;
  /** \brief Dimension d of the discrete model (kept PCA modes), set by detectSymmetries;
    * the dense stages leave it as it is and keep their own in dense_dimension. */
  int dimension = 0;
  /** \brief The discrete model's kept eigenvalues λ_1 ≥ … ≥ λ_d (variances in R^{3n}). */
  Eigen::VectorXd eigenvalues;
  /** \brief All its PCA eigenvalues before the 10 % threshold (for inspection). */
  Eigen::VectorXd all_eigenvalues;
  /** \brief Id of the reference instance: instances[0] (the graph match's source) after
    * detectSymmetries; computeDense makes it the complete instance nearest to the discrete
    * model's mean, the one whose region is warped onto the others. */
  int reference_instance = 0;
  /** \brief The reference first, then the complete instances, then the partial ones kept
    * by the refinement. */
  std::vector<DetectedInstance> instances;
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
  /** \brief The dense subspace model S = {S1, f2(S1), …} (stage 9; null until built):
    * the reference region's points and their warps onto the complete instances, its
    * dimension, kept and all eigenvalues, and σ. */
  SubspaceModel::Ptr dense_model;
  int dense_dimension = 0;
  Eigen::VectorXd dense_eigenvalues;
  Eigen::VectorXd dense_all_eigenvalues;
  double dense_sigma = 0.0;

  /** \brief The dimension of the group's final model: the dense one once built, else the
    * discrete one (what report.json calls "dimension"). */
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

/** \brief What the detection stages (5–7) produce. */
struct DetectionResult
{
  std::vector<DetectedGroup> groups;
  /** \brief Counters of the graph matching. */
  GraphMatchingStatistics matching;
  /** \brief Graph-matching groups dropped for fewer than 2 complete instances with
    * finite samples. */
  int groups_dropped = 0;
  /** \brief Groups dropped by computeDense as parts of an earlier group's pattern (most
    * of their instances inside that group's instances; dense.drop_nested). */
  int groups_nested = 0;
  /** \brief Absolute values in force: refinement truncation distance, labelling radius. */
  double truncation_distance = 0.0;
  /** \brief True once Pipeline::computeDense has run on this result; the prism margin it
    * used (absolute). */
  bool dense = false;
  double region_margin = 0.0;
};

/** \brief What the semi-supervised stages produce (Pipeline::computeSeeded). */
struct SeededFeatures
{
  /** \brief The automatic features with the seeded feature graph in place of the crease
    * graph (radii and the crease skeleton stay: the refinement and the dense stages use
    * them). */
  FeatureResult features;
  /** \brief The clicked pattern's group (the first example its reference). */
  GraphMatchingResult matches;
  /** \brief Absolute values in force: descriptor radius R, working-sample spacing. */
  double descriptor_radius = 0.0;
  double sample_spacing = 0.0;
  /** \brief Working points, candidate feature points before suppression, feature points
    * (graph nodes), pattern edges, anchors tried and matches found before the overlap
    * resolution. */
  std::size_t samples = 0;
  std::size_t candidates = 0;
  std::size_t feature_points = 0;
  std::vector<std::pair<int, int>> pattern;
  int anchors = 0;
  int matches_found = 0;
  /** \brief σ_descr per clicked type. */
  std::vector<double> sigma;
};

/** \brief Everything Pipeline::run produced on one cloud. */
struct PipelineRun
{
  /** \brief The cloud the stages ran on: the loaded input, or its Poisson resampling
    * (a mesh; LoadedCloud::row_to_analysis maps the file's rows onto it). */
  LoadedCloud analysis;
  /** \brief medianSurfaceVariation of the input (256 neighbours). */
  double surface_variation = 0.0;
  /** \brief The points fill a volume (surface variation above 0.22, automatic mode): no
    * stage ran, nothing found. */
  bool volume = false;
  /** \brief The noise σ (estimateNoise, 48 neighbours), file units. */
  double noise = 0.0;
  /** \brief Poisson-resampled first (asked for, or automatic above
    * poisson.auto_noise_spacing × spacing in the automatic mode). */
  bool resampled = false;
  FeatureResult features;
  /** \brief The discrete detection (detectSymmetries), as that stage left it. */
  DetectionResult discrete;
  /** \brief The final detection: the discrete one with the dense stages' regions,
    * correspondences and models (computeDense). */
  DetectionResult detection;
  /** \brief One row per input file row (PointInstanceLabel). */
  pcl::PointCloud<PointInstanceLabel> labels;
  /** \brief The semi-supervised mode ran (seeds given), and what its stages found. */
  bool seeded = false;
  SeededFeatures seeded_features;
  /** \brief The curvature fit radius in force, in spacings: curvature.radius_spacing, or
    * the finer one the fallback chose (curvature.finer_fallback). */
  double radius_spacing = 0.0;
  /** \brief The fallback's runs: radius (spacings) and the fraction of analysis points
    * their instances cover; empty when it did not run. */
  std::vector<std::pair<double, double>> finer_runs;
};

/** \brief The rows of labels (labelPoints' output) per instance label; rows of no instance
  * (label 0) are not counted. */
std::map<std::uint32_t, std::size_t>
countLabelledRows (const pcl::PointCloud<PointInstanceLabel>& labels);

/** \brief Runs the pipeline's stages on a loaded cloud.
  *
  * Holds a copy of the parameters; not thread-safe (one run at a time per object).
  * Progress messages go to the callback set with setProgress (the tools print them
  * with -v).
  *
  * \code
  * pcl_subsym::Parameters params; // the paper's defaults, lengths relative to the spacing
  * pcl_subsym::Pipeline pipeline (params);
  * const pcl_subsym::PipelineRun run = pipeline.run (pcl_subsym::loadCloud ("facade.pcd"));
  * for (const auto& g : run.detection.groups)
  *   std::cout << g.instances.size () << " instances, dimension " << g.modelDimension () << "\n";
  * // run.labels: one PointInstanceLabel per row of the file
  * \endcode
  */
class Pipeline
{
public:
  /** \brief Above this median surface variation (medianSurfaceVariation, 256 neighbours)
    * the points fill a volume rather than sample a surface, and run () reports nothing
    * found without running the stages. Points uniform in a cube measure 0.27, every
    * surface we have (synthetic scenes up to 0.5 % noise, real facades, streets, statues)
    * at most 0.15: on noise the stages found "groups" of chance coincidences (20k points
    * in a cube: 16 groups in 35 s). */
  static constexpr double kMaxSurfaceVariation = 0.22;
  /** \brief Neighbours of the noise estimate's plane fits (estimateNoise): with noise near
    * the spacing, 16 nearest neighbours prefer the points displaced toward the query and
    * measure σ low (the 300k facade at σ = 0.044: 0.028); 48 reach far enough to see it. */
  static constexpr int kNoiseNeighbours = 48;

  explicit Pipeline (const Parameters& params = Parameters ());

  /** \brief Progress callback: (stage, message). */
  void
  setProgress (std::function<void (const std::string&, const std::string&)> progress)
  {
    progress_ = std::move (progress);
  }

  /** \brief The whole job on a loaded cloud, as pcl_subsym_detect runs it:
    *  - "surface": the median surface variation; points that fill a volume (above 0.22;
    *    uniform in a cube: 0.27, every surface we have: at most 0.15) have no surface
    *    whose parts could repeat, and no stage runs (the seeded mode trusts its examples);
    *  - "noise": estimateNoise; above poisson.auto_noise_spacing spacings (automatic mode)
    *    or with poisson, the cloud is Poisson-resampled ("poisson") and the stages run on
    *    the mesh (the seeded mode only when asked: its descriptors average over balls,
    *    and the resampling's cell is coarse enough at 0.5 % noise to erase the parts);
    *  - computeFeatures, then detectSymmetries (automatic) or computeSeeded and
    *    detectSymmetries on its graph (seeded: seeds given), computeDense, labelPoints;
    *  - "finer_fallback" (automatic mode, curvature.finer_fallback): when no group was
    *    found and the matching spent its whole budget, the stages run again at 0.8 and
    *    0.65 times the fit radius, and the run whose instances cover the most points is
    *    the result (PipelineRun::radius_spacing, finer_runs).
    * \param[in] input the loaded cloud (loadCloud)
    * \param[in] seeds clicked examples (loadSeeds), or null for the automatic mode
    * \param[in] poisson resample first whatever the noise
    * \throws InputError for seeds off the surface, or whose first example's clicks are not
    * connected on it; StageError on an internal failure */
  PipelineRun
  run (const LoadedCloud& input, const SeedExamples* seeds = nullptr, bool poisson = false);

  /** \brief Stages 2–4: signed curvature (radius = curvature.radius_spacing × spacing),
    * crease segmentation (threshold creases.threshold / diagonal, or automatic; graph
    * radius creases.neighbour_radius_spacing × spacing), feature graph (spurs shorter
    * than graph.min_edge_length_radii × that radius pruned). */
  FeatureResult
  computeFeatures (const LoadedCloud& input);

  /** \brief Stages 5–7 on the features of the same input:
    *  - "matching": GraphMatching on the feature graph (the matching group of the
    *    parameters, general.seed and general.threads);
    *  - "discrete_model": per graph-matching group, arc-length samples
    *    (subspace.samples_per_edge per reference edge, nodes included) and a SubspaceModel
    *    (Procrustes + PCA, subspace.eigenvalue_threshold, subspace.max_dimension) of the
    *    COMPLETE instances (the reference counted; fewer than 2 drops the group), with
    *    σ = max(subspace.sigma × |b0|, the examples' RMS residual outside the kept modes:
    *    "σ corresponds to the noise level in the data (including small effects not modeled
    *    by our subspace model)"); T, β and the Mahalanobis distance per complete instance;
    *  - "refinement": every partial match is fitted to the model (SubspaceRegistration,
    *    Eq. 2: truncated point-to-plane ICP alternating with the coefficient projection,
    *    truncation subspace.truncation_radii crease-graph radii, at most
    *    subspace.max_iterations iterations) with the thinned crease points near it as the
    *    target (their crease-centre positions, the cloud's normals), from the rigid fit
    *    of its covered sample columns to the mean and the coefficients those columns
    *    imply; kept (complete = false) when the fitness is at least
    *    subspace.min_fitness and both Mahalanobis distances are at most
    *    subspace.max_mahalanobis: of the observed shape (the fitted samples moved by their
    *    point-to-plane residuals to the crease points) and of the partial's matched
    *    samples in the fitted pose (completed by the fitted model). The first alone is
    *    blind to crease points beyond the truncation distance (a door's corners under a
    *    window's arch); the second checks the graph match's own geometry.
    * A graph match is unique only up to the symmetries of the reference subgraph (e.g.
    * the left-right mirror of a window's crease graph, which the matching's attribute
    * tests cannot tell apart when node angles are off by a few degrees): before the model
    * is built, every instance's samples are composed with a symmetry (column
    * permutation): of those whose rigid fit to the reference's samples has a residual
    * within 1.5 × the smallest, the one whose fit turns least (an exact symmetry of the
    * shape, like a key's half turn, fits as well as the identity; repeated parts are
    * taken to correspond in the orientation they share).
    * Labels are assigned in order (groups, then instances), starting at 1.
    * \throws StageError when a stage fails internally (inconsistent inputs).
    * \note Berner et al. 2011, §4.1 ("Multiple instances", "Building a discrete subspace
    * model", "Discrete refinement"). */
  DetectionResult
  detectSymmetries (const LoadedCloud& input, const FeatureResult& features);

  /** \brief Stages 6–7 alone (discrete model and refinement, as detectSymmetries) on
    * graph matches found elsewhere: the semi-supervised mode's clicked pattern. */
  DetectionResult
  detectSymmetries (const LoadedCloud& input, const FeatureResult& features, const GraphMatchingResult& matches);

  /** \brief The semi-supervised mode's stages 2–5 (Berner et al. 2011, §4.3) on the
    * automatic features of the same input:
    *  - "seeded_graph": SeededFeatureGraph with R = seeds.descriptor_radius_fraction ×
    *    the shortest distance between two clicks of one example (median over the
    *    examples), at least seeds.min_descriptor_radius_spacing spacings; working sample
    *    spacing seeds.sample_spacing_fraction × R (never below the cloud's spacing);
    *  - "seeded_matching": SeededMatching of the clicked pattern with the matching
    *    group's length ratio and angle tolerance.
    * \param[in] clicks clicks[e][k]: the analysis-cloud index of the k-th click of
    * example e
    * \throws StageError when a stage fails internally. */
  SeededFeatures
  computeSeeded (const LoadedCloud& input, const FeatureResult& features, const std::vector<std::vector<int>>& clicks);

  /** \brief Stages 8–9 on a detection of the same input:
    *  - "regions": every instance's dense points, cut out by InstanceRegionExtraction
    *    (prism over the convex hull of its outline, grown by dense.margin_radii
    *    crease-graph radii; every point to at most one instance over all groups). The
    *    outline is the instance's arc-length samples of its matched crease lines, with the
    *    columns a partial match misses taken from its fitted model shape T (b0 + B β);
    *  - "dense_correspondence": per group, the reference (from here on the complete
    *    instance with the smallest Mahalanobis distance) region warped onto every other
    *    instance's region by TpsWarper (the discrete matches' sample columns as boundary
    *    constraints, λ_d annealed from 0; grid, weights and iterations from the dense
    *    group); every point of the instance corresponds to the reference point whose warp
    *    lands nearest to it;
    *  - "dense_model": per group with at least 2 complete instances, the dense subspace
    *    model (Procrustes + PCA) of the reference region and its warps onto the complete
    *    instances, σ as for the discrete model, kept in the group's dense_* fields (the
    *    discrete model's dimension and eigenvalues stay as they were), and every
    *    instance's dense_transform, dense_coefficients and dense_mahalanobis those of its
    *    warped reference in the dense model (its discrete T, β and distance stay).
    * The discrete detection is not changed: the result is a copy of it with the dense
    * fields added (and the groups dropped above removed).
    * \throws StageError when a stage fails internally. */
  DetectionResult
  computeDense (const LoadedCloud& input, const FeatureResult& features, const DetectionResult& discrete);

  /** \brief Labels from the dense regions (run computeDense first): every point of an
    * instance's region gets its label and group, and u v w = the position of the reference
    * point it corresponds to (its own position on the reference). One row per point of
    * the file, in file order (points the loader dropped keep NaN coordinates and no
    * label); for a Poisson-resampled input (poissonResample) each row takes the results of
    * its nearest mesh vertex and keeps its own position. Positions and u v w are written
    * in the file's frame (LoadedCloud::offset added back); countLabelledRows gives each
    * instance's rows. Timed as stage "labels".
    * \param[in] input the loaded cloud
    * \param[in] detection its detection, dense stages run
    * \param[out] labels the rows of labels.pcd
    * \throws PreconditionError when computeDense has not run on the detection, or when the
    * input's row map does not cover its file rows */
  void
  labelPoints (const LoadedCloud& input, const DetectionResult& detection, pcl::PointCloud<PointInstanceLabel>& labels);

  /** \brief Stage times of the runs so far, in order. */
  const StageTimings&
  timings () const
  {
    return timings_;
  }

  const Parameters&
  parameters () const
  {
    return params_;
  }

private:
  void
  report (const std::string& stage, const std::string& message) const;

  /** The finer-scale fallback of run (curvature.finer_fallback): runs the stages at
    * finer fit radii and keeps the one whose instances cover the most points. */
  void
  tryFinerScales (const LoadedCloud& in, PipelineRun& run);

  Parameters params_;
  StageTimings timings_;
  std::function<void (const std::string&, const std::string&)> progress_;
};

} // namespace pcl_subsym
