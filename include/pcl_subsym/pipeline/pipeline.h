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
#include <pcl_subsym/pipeline/stage_results.h>
#include <pcl_subsym/point_types.h>
#include <pcl_subsym/subspace/subspace_model.h>

#include <pcl/PointIndices.h>

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <memory>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace pcl
{
namespace search
{
template <typename PointT>
class Search;
} // namespace search
} // namespace pcl

namespace pcl_subsym
{

/** \brief Wall time per stage, in the order the stages ran (seconds). */
using StageTimings = std::vector<std::pair<std::string, double>>;

/** \brief What the semi-supervised stages produce (Pipeline::computeSeeded). */
struct SeededFeatures
{
  /** \brief The automatic features with the seeded feature graph in place of the crease
    * graph (radii and the crease skeleton stay: the refinement and the dense stages use
    * them). */
  Features features;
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
  Features features;
  /** \brief The discrete detection (detectSymmetries). */
  DiscreteDetection discrete;
  /** \brief The final detection: the dense stages' regions, correspondences and models
    * on the discrete one (computeDense). */
  DenseDetection detection;
  /** \brief One row per input file row (labelPoints). */
  Labels labels;
  /** \brief The semi-supervised mode ran (seeds given), and what its stages found. */
  bool seeded = false;
  SeededFeatures seeded_features;
  /** \brief The matching's degree tolerance in force: matching.max_degree_difference, or
    * one more when the relaxed run (matching.relaxed_degree) covered more of the surface;
    * the fraction of the analysis points the instances of each run cover (relaxed_coverage
    * negative when that run did not take place). */
  int max_degree_difference = 0;
  double coverage = 0.0;
  double relaxed_coverage = -1.0;
  /** \brief The curvature fit radius in force, in spacings: curvature.radius_spacing, or
    * the finer one the fallback chose (curvature.finer_fallback). */
  double radius_spacing = 0.0;
  /** \brief The fallback's runs: radius (spacings) and the fraction of analysis points
    * their instances cover; empty when it did not run. */
  std::vector<std::pair<double, double>> finer_runs;
  /** \brief The border-line alternative (creases.try_borders): the border lines it added
    * to the crease graph (0 when there were none, and so no run), the coverage of its
    * better degree rule (negative when it did not run), and whether its detection was
    * kept (features, discrete and dense detection, max_degree_difference then are its). */
  std::size_t border_lines = 0;
  double border_coverage = -1.0;
  bool borders_kept = false;
};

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
    *  - "relaxed_degree" (automatic mode, matching.relaxed_degree): detectSymmetries and
    *    computeRegions again with matching.max_degree_difference + 1; the run whose
    *    instances' regions cover more of the analysis points is kept (the first on a tie),
    *    and only it goes on to computeCorrespondences;
    *  - "borders" (automatic mode, creases.try_borders with creases.borders off): the
    *    border lines (BoundaryLines) added to the crease lines, and where there are any,
    *    the matching (both degree rules) and the regions on their graph; kept when its
    *    regions cover at least creases.borders_gain times as many points as the kept run
    *    of the crease graph (PipelineRun::border_lines, border_coverage, borders_kept);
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
  Features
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
  DiscreteDetection
  detectSymmetries (const LoadedCloud& input, const Features& features);

  /** \brief Stage 5 alone ("matching": GraphMatching on the feature graph with the
    * matching group of the parameters, general.seed and general.threads), the first step
    * of detectSymmetries. */
  GraphMatchingResult
  matchGraph (const Features& features);

  /** \brief Stages 6–7 alone (discrete model and refinement, as detectSymmetries) on
    * graph matches found elsewhere: matchGraph's, or the semi-supervised mode's clicked
    * pattern. */
  DiscreteDetection
  detectSymmetries (const LoadedCloud& input, const Features& features, const GraphMatchingResult& matches);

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
  computeSeeded (const LoadedCloud& input, const Features& features, const std::vector<std::vector<int>>& clicks);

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
    * The discrete detection is read, not changed: each DenseGroup and DenseInstance
    * starts as a copy of its discrete one (the groups and duplicates dropped above
    * removed, ids and labels renumbered over what is left).
    * \throws StageError when a stage fails internally. */
  DenseDetection
  computeDense (const LoadedCloud& input, const Features& features, const DiscreteDetection& discrete);

  /** \brief The first half of computeDense: stage "regions" alone. Every instance has its
    * dense_indices (dense_reference -1 and dense_uvw NaN throughout), no group a dense
    * model yet; the run's alternatives are compared on it before the warps are paid for. */
  DenseDetection
  computeRegions (const LoadedCloud& input, const Features& features, const DiscreteDetection& discrete);

  /** \brief The second half of computeDense: stages "dense_correspondence" and
    * "dense_model" on the result of computeRegions (of the same input and features),
    * returned as a copy with the correspondences and dense models added. */
  DenseDetection
  computeCorrespondences (const LoadedCloud& input, const Features& features, const DenseDetection& regions);

  /** \brief Labels from the dense regions: every point of an
    * instance's region gets its label and group, and u v w = the position of the reference
    * point it corresponds to (its own position on the reference). One row per point of
    * the file, in file order (points the loader dropped keep NaN coordinates and no
    * label); for a Poisson-resampled input (poissonResample) each row takes the results of
    * its nearest mesh vertex and keeps its own position. Positions and u v w are written
    * in the file's frame (LoadedCloud::offset added back); countLabelledRows gives each
    * instance's rows. Timed as stage "labels".
    * \param[in] input the loaded cloud
    * \param[in] detection its dense detection (computeDense)
    * \return the rows of labels.pcd
    * \throws PreconditionError when the input's row map does not cover its file rows */
  Labels
  labelPoints (const LoadedCloud& input, const DenseDetection& detection);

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

  /** The relaxed-degree run of run (matching.relaxed_degree): stages 5–7 and the regions again with the
    * degree rule relaxed by one on the same features; kept when it covers more, skipped
    * after the matching when that finds the strict run's groups again. */
  void
  tryRelaxedDegree (const LoadedCloud& in, const GraphMatchingResult& strict_matches, PipelineRun& run);

  /** The border-line alternative of run (creases.try_borders): the crease features with
    * the border lines added, matched (both degree rules) and cut into regions; kept when
    * they cover creases.borders_gain times what the crease graph's best run covers. */
  void
  tryBorders (const LoadedCloud& in, PipelineRun& run);

  /** Stage 3b, border lines (BoundaryLines) added to the crease lines of r, its skeleton
    * merged with theirs; returns the number of lines added. */
  std::size_t
  addBorderLines (const LoadedCloud& input, const std::shared_ptr<pcl::search::Search<pcl::PointNormal>>& tree,
                  Features& r);

  /** Stage 4, the feature graph of r's skeleton. */
  void
  buildGraph (Features& r);

  /** The finer-scale fallback of run (curvature.finer_fallback): runs the stages at
    * finer fit radii and keeps the one whose instances cover the most points. */
  void
  tryFinerScales (const LoadedCloud& in, PipelineRun& run);

  Parameters params_;
  StageTimings timings_;
  std::function<void (const std::string&, const std::string&)> progress_;
};

} // namespace pcl_subsym
