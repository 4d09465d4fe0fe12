/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The parameter set of the pipeline: one place that holds every value the orchestrating
 * class and the tools use, with the paper's values as defaults and lengths expressed
 * relative to the input's scale (multiples of the point spacing h = sqrt(area per point),
 * see computeScale, or fractions of the
 * bounding-box diagonal), so the same defaults work on millimetres and on metres.
 *
 * PCL users who drive single classes set absolute values through the classes' setters;
 * this struct is the Open3D-style "parameters with defaults" view the tools fill from JSON.
 */
#pragma once

#include <pcl_subsym/io/json_util.h>

#include <nlohmann/json_fwd.hpp>

#include <functional>
#include <stdexcept>
#include <string>

namespace pcl_subsym
{

/** \brief An unknown parameter name, a value of the wrong type, or a value out of
  * range. what() names the parameter (and the file, when read from one). */
class ParameterError : public std::runtime_error
{
public:
  explicit ParameterError (const std::string& what) : std::runtime_error (what) {}
};

/** \brief Every tunable value of the pipeline, grouped by stage.
  *
  * JSON form: one object per group, e.g. `{ "curvature": { "radius_spacing": 5 } }`.
  * A configuration file may set any subset; unknown groups or keys, wrong types and
  * out-of-range values are rejected by name (ParameterError).
  */
struct Parameters
{
  /** \brief General settings. */
  struct General
  {
    /** \brief Seed of every random choice (same seed, same result). */
    int seed = 1;
    /** \brief Worker threads; 0 = all cores. */
    int threads = 0;
  } general;

  /** \brief Stage 0: loading and normal estimation (when the file has no normals). */
  struct Normals
  {
    /** \brief Neighbours for pcl::NormalEstimationOMP. */
    int k = 16;
    /** \brief Re-estimate normals even when the file has them. */
    bool recompute = false;
  } normals;

  /** \brief Stage 2: signed principal curvature (MLS quadric fit, §4.1 [DB02]). */
  /** \brief Stage 1 (optional, `--poisson`): Poisson resampling of raw scans, §6 (see
    * PoissonOptions for the rules behind the defaults). */
  struct Poisson
  {
    /** \brief Octree depth; 0 = the smallest whose finest cell is at most
      * cell_spacing spacings. */
    int depth = 0;
    double cell_spacing = 1.6;
    /** \brief Fewest points per octree leaf, and the screening weight. */
    double samples_per_node = 1.5;
    double point_weight = 4.0;
    /** \brief Mesh vertices farther than this many spacings from every input point are
      * trimmed (0 = keep Poisson's closed surface). */
    double trim_spacing = 1.6;
    /** \brief The finest cell is also at least this many noise σ (estimateNoise). */
    double noise_cells = 3.0;
    /** \brief pcl_subsym_detect resamples without --poisson when the estimated noise σ
      * exceeds this many spacings (0 = only with --poisson). 0.2: noise-free
      * samplings measure ~0 (the synthetic scenes: below 0.01), while at a fifth of the
      * spacing the crease graph starts to fragment (the 100k facade at 0.2 % noise,
      * σ = 0.55 spacings, loses every window without resampling and keeps all 15 with it). */
    double auto_noise_spacing = 0.2;
  } poisson;

  struct Curvature
  {
    /** \brief Fit radius in point spacings (3.1 h: 4 mean nearest-neighbour distances of
      * the jittered grid it was first tuned on). */
    double radius_spacing = 3.1;
  } curvature;

  /** \brief Stage 3: crease segmentation (threshold on |kmax| and thinning, §4.1). */
  struct Creases
  {
    /** \brief |kmax| threshold in units of 1/diagonal; 0 = automatic from the
      * curvature distribution. */
    double threshold = 0.0;
    /** \brief Neighbourhood-graph radius of the crease stage, in point spacings: about
      * 14 neighbours on average. */
    double neighbour_radius_spacing = 2.1;
    /** \brief Low threshold of the hysteresis, as a fraction of the threshold: points
      * above it continue a line that a point above the threshold seeds. */
    double hysteresis = 0.5;
    /** \brief Trace the crease lines (true) or thin the thresholded regions (the paper's
      * erosion). */
    bool tracing = true;
    /** \brief Add the surface's border lines (BoundaryLines: where the scanned surface
      * ends, e.g. glass that returned nothing, reveals the scanner did not see) to the
      * feature graph as lines of kind 0. Off by default: on the NUIST facades it did not
      * raise F1 (the matching still returns 2-edge fragments there), and on the
      * synthetic scenes the short border pieces along the walls' thin sides cost a
      * window at some seeds (see the README's border-line figures). */
    bool borders = false;
    /** \brief Largest angular gap between a point's neighbours (within the curvature fit
      * radius) above which it is a border point, in degrees. */
    double border_angle_deg = 126.0;
  } creases;

  /** \brief Stage 4: feature graph. */
  struct Graph
  {
    /** \brief Spur edges shorter than this many crease-graph radii
      * (creases.neighbour_radius_spacing x spacing) are pruned, short edges between
      * crossings contracted. */
    double min_edge_length_radii = 2.0;
    /** \brief Edges between crossings (or corners, ridge / valley meetings) shorter than
      * this many curvature fit radii (curvature.radius_spacing x spacing) are contracted:
      * creases that short lie inside their neighbours' fits, so they survive thinning by
      * chance and the copies of a pattern would get different graphs (3, not 2: thinned
      * creases measure up to a fit radius short; 3.5 since the lines are traced: the 300k
      * facade's reveal corners, 0.3 deep, measure 2.9-3.1 fit radii, and at 3 half of
      * its windows kept them). 0 = off (contraction below min_edge_length_radii only). */
    double bridge_length_fit_radii = 3.5;
    /** \brief A crease line turning by more than this (degrees) over two fit radii gets a
      * node there, so a corner is a node whether or not the short crease meeting it was
      * resolved; 0 = no corner nodes. 60: a box corner measures ~90, an arc of radius r
      * turns by 2 R / r over the chords of 2 fit radii R, so arcs above ~2 R get none. */
    double corner_angle_deg = 60.0;
    /** \brief A ridge-only node and a valley-only node closer than this many curvature fit
      * radii (no edge between them) are merged: the two sides of a step whose crease
      * between them was lost below the resolution. 0 = no merging. The merge stands in for
      * the bridge contraction where that crease was not traced, so that both give the same
      * graph: the same length, 3.5 (at 3, two of the 300k random facade's windows, whose
      * reveal-corner crease was lost, kept their corners 3.05 and 3.13 fit radii apart
      * unmerged while the other 13 had theirs contracted as bridges). */
    double step_merge_fit_radii = 3.5;
  } graph;

  /** \brief Stage 5: randomized greedy graph matching (§4.1), mapped onto
    * GraphMatchingParameters (general.seed and general.threads are passed through).
    * Only the ratios and counts are exposed; they do not depend on the units. */
  struct Matching
  {
    /** \brief Edges match only if max(l, l') / min(l, l') ≤ this (paper: 3). */
    double max_length_ratio = 3.0;
    /** \brief ... and their mean crease curvatures agree in sign up to this factor
      * (paper: 3). */
    double max_curvature_factor = 3.0;
    /** \brief ... and the degrees of corresponding end nodes differ by at most this
      * (paper: ±1). */
    int max_degree_difference = 1;
    /** \brief ... and the angles to the already matched edges agree up to this, in
      * degrees (paper: ±10°). */
    double max_angle_difference_deg = 10.0;
    /** \brief Skip degree-2 nodes of over-segmented edges (paper: yes). */
    bool over_segmentation = true;
    /** \brief A pairwise match needs at least this many graph elements (paper: 5). */
    int min_elements = 5;
    /** \brief Random seed edges per outer iteration (paper: 200). */
    int rounds = 200;
    /** \brief Outer iterations (paper: 100). */
    int outer_iterations = 100;
    /** \brief Matches must cover this fraction of the largest match (paper: 60 %). */
    double min_overlap = 0.6;
    /** \brief Complete instances (the reference counted) a group needs. 3, not the
      * matcher's minimum of 2: a shape space from two examples is the line through them,
      * so any two similar pieces qualify — the two end caps of a cornice, the two ends of
      * a bench — and they are rarely what a user means by a repeated part. */
    int min_complete_instances = 3;
    /** \brief At most this many groups (0 = no cap). */
    int max_groups = 16;
    /** \brief Work budget of one search and of all searches, in elementary match tests
      * (~0.1 µs each; 0 = unlimited). */
    double max_work = 4.0e6;
    double max_total_work = 8.0e6;
  } matching;

  /** \brief Stages 6–7: the discrete subspace model of each group (Eq. 1) and the
    * refinement of its partial matches (Eq. 2), §4.1. */
  struct Subspace
  {
    /** \brief Keep PCA modes with eigenvalue ≥ this fraction of the largest (paper:
      * 10 %). */
    double eigenvalue_threshold = 0.1;
    /** \brief Largest subspace dimension; -1 = no cap. */
    int max_dimension = -1;
    /** \brief Floor of σ, the isotropic covariance σ²I added in the Mahalanobis
      * distance, as a per-sample RMS deviation relative to the model's RMS radius (the
      * absolute floor is this × |b0|, b0 the centred mean long vector). σ itself is the
      * larger of the floor and the noise level of the complete instances (their RMS
      * residual outside the kept modes). */
    double sigma = 0.01;
    /** \brief Arc-length samples per reference edge. */
    int samples_per_edge = 16;
    /** \brief Place the samples along matched chains by their turning
      * (alignChainsByTurning: a window's spring points correspond wherever they fall along
      * its outline) instead of by plain normalised arc length (the paper). */
    bool align_turning = true;
    /** \brief Truncation distance of the refinement ICP, in crease-graph radii
      * (creases.neighbour_radius_spacing × spacing). */
    double truncation_radii = 3.0;
    /** \brief Iterations of the refinement ICP. */
    int max_iterations = 50;
    /** \brief Partial matches are kept only with a Mahalanobis distance ≤ this (paper:
      * 3), for both the fitted crease points and the matched samples. */
    double max_mahalanobis = 3.0;
    /** \brief ... and with at least this fraction of the model's samples within the
      * truncation distance of a crease point after the fit. */
    double min_fitness = 0.5;
  } subspace;

  /** \brief Stages 8–9: dense regions, dense correspondences (thin-plate deformable ICP)
    * and the dense subspace model, §4.2. */
  struct Dense
  {
    /** \brief Growth of an instance's enclosing prism around its outline (the matched
      * crease lines), in crease-graph radii (see InstanceRegionExtraction). */
    double margin_radii = 0.5;
    /** \brief Height extension of the prism beyond the outline's height range, as a
      * fraction of the outline hull's minimum width. */
    double depth_extension = 0.25;
    /** \brief TPS grid cells along the longest side of the reference region. */
    int grid_resolution = 12;
    /** \brief λ_r, λ_b and the final λ_d of the TPS warp (scale-free, see TpsWarper;
      * its defaults: λ_r = 1e-6 sits between following match noise (1e-7) and flattening
      * bends (1e-5)). */
    double regularization = 1e-6;
    double boundary_weight = 1.0;
    double data_weight = 1.0;
    /** \brief Rounds of sliding the boundary constraints along their matched crease
      * edges before the warp (each a λ_d = 0 thin-plate solve; 0 = keep the arc-length
      * correspondences). */
    int slide_iterations = 0;
    /** \brief The warp's boundary constraints are the crease samples as the discrete
      * model reconstructs them (T (b0 + B β) of each instance), put back onto the
      * instance's own crease lines; false = the raw samples. The model keeps what the
      * instances share and drops each one's sampling noise (where its nodes and crease
      * points happened to fall), which would otherwise stay in the dense map. */
    bool model_boundary = true;
    /** \brief Drop a group when at least half its instances each have three quarters of
      * their outline inside an instance of a group found before it (the rest of a
      * repeated object once its first group is matched: a part of that pattern). */
    bool drop_nested = true;
    /** \brief Outer iterations of the TPS warp (the first with λ_d = 0). */
    int iterations = 6;
    /** \brief Data-term truncation of the TPS warp, in crease-graph radii; 0 = the
      * warper's automatic 5 % of the reference region's bounding-box diagonal. */
    double truncation_radii = 0.0;
  } dense;

  /** \brief The semi-supervised mode (--seeds): descriptors of the clicked points,
    * candidate feature points, their geodesic Voronoi graph and the match of the
    * examples' pattern, §4.3. Lengths are relative to the clicked examples' size, so
    * nothing depends on the units. */
  struct Seeds
  {
    /** \brief Descriptor ball radius R as a fraction of the shortest distance between
      * two clicked points of one example (the median over the examples). */
    double descriptor_radius_fraction = 0.25;
    /** \brief ... but at least this many point spacings (a ball needs samples). */
    double min_descriptor_radius_spacing = 4.0;
    /** \brief The descriptors and the geodesics run on a subsample of the cloud with
      * this spacing, as a fraction of R (never finer than the cloud). */
    double sample_spacing_fraction = 0.2;
    /** \brief Points within this fraction of R of a click enter its feature type's
      * model with it (a click is only so precise). */
    double click_radius_fraction = 0.34;
    /** \brief σ_descr as a multiple of the clicked examples' RMS descriptor spread (the
      * paper asks the user; this is the data-driven default). */
    double sigma_scale = 1.0;
    /** \brief Candidates: Mahalanobis distance to a type's model at most this (paper:
      * three sigma). */
    double max_mahalanobis = 3.0;
    /** \brief Non-maximum suppression radius among candidates, as a fraction of R. */
    double suppression_fraction = 1.0;
    /** \brief A match may miss at most this fraction of the pattern's points (a
      * partial instance, refined against the model like the automatic mode's). */
    double max_missing_fraction = 0.25;
    /** \brief A match's region image must correlate with the examples' at least this
      * fraction of their own agreement. */
    double min_region_correlation = 0.65;
    /** \brief Move each match's corners to where its region correlates best first
      * (default false: measured on the 100k facade it found the same 13 windows with 2
      * more false ones and no better correspondences). */
    bool refine = false;
  } seeds;

  /** \brief Non-local denoising (pcl_subsym_denoise, §5). The MLS radius follows the
    * sampling and the noise, so the same defaults work in any unit. */
  struct Denoise
  {
    /** \brief MLS radius: at least this many mean point spacings (a quadric fit wants
      * some 30 samples in its ball on one instance: 3 spacings hold about 28) ... */
    double radius_spacing = 3.0;
    /** \brief ... and at least this many noise σ (estimated), so a fit sees the surface
      * through the noise. */
    double radius_noise = 3.0;
    /** \brief Order of the MLS polynomial. */
    int polynomial_order = 2;
    /** \brief Neighbours of each point's local rigid map between its instance and the
      * group's reference (the map averages the noise of this many correspondences). */
    int map_neighbours = 64;
    /** \brief An instance whose pulled-back points lie farther (RMS) from the pooled
      * surface than this many noise σ is not pooled but smoothed by plain MLS. */
    double max_residual_ratio = 1.2;
    /** \brief Also smooth the points outside the instances by plain MLS (--local). */
    bool local = false;
  } denoise;

  /** \brief Shape completion (pcl_subsym_complete, §5). */
  struct Complete
  {
    /** \brief A point of an instance's fitted model shape is missing when no input
      * point lies within this many mean spacings of it. */
    double hole_spacing = 2.0;
    /** \brief An instance is completed only when at least this fraction of its model's
      * points are missing (a complete instance misses a few to sampling gaps). */
    double min_missing_fraction = 0.05;
    /** \brief Grid cells along an instance's longest side of the map between the
      * instances. */
    int map_grid_cells = 8;
  } complete;

  /** \brief Read a configuration file and apply it on top of the current values.
    * \throws ParameterError naming the file and the key; json::Error on bad syntax. */
  void
  loadFile (const std::string& path);

  /** \brief Apply a JSON object on top of the current values.
    * \throws ParameterError naming the key ("curvature.radius_spacing: …"). */
  void
  apply (const nlohmann::ordered_json& config);

  /** \brief All values, grouped, as JSON (what --print-config prints): integer
    * parameters as integers, the others as doubles, booleans as booleans. */
  nlohmann::ordered_json
  toJson () const;

  /** \brief Check every value against its range; throws ParameterError. */
  void
  validate () const;

  /** \brief Visit each parameter: (group.key, doc, value as JSON). For help texts. */
  void
  describe (const std::function<void (const std::string& name, const std::string& doc,
                                      const nlohmann::ordered_json& value)>& visit) const;
};

} // namespace pcl_subsym
