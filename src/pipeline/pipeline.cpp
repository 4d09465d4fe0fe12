#include <pcl_subsym/error.h>
#include <pcl_subsym/features/boundary_lines.h>
#include <pcl_subsym/features/crease_segmentation.h>
#include <pcl_subsym/features/signed_curvature.h>
#include <pcl_subsym/pipeline/pipeline.h>
#include <pcl_subsym/features/normal_orientation.h>
#include <pcl_subsym/subspace/discrete_samples.h>
#include <pcl_subsym/subspace/subspace_registration.h>

#include "pipeline_detail.h"

#include <pcl/console/time.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/search/kdtree.h>

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <sstream>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace pcl_subsym
{

Pipeline::Pipeline (const Parameters& params) : params_ (params)
{
  params_.validate ();
}

void
Pipeline::report (const std::string& stage, const std::string& message) const
{
  if (progress_)
    progress_ (stage, message);
}

FeatureResult
Pipeline::computeFeatures (const LoadedCloud& input)
{
  FeatureResult r;
  const auto& cloud = input.cloud;
  const double spacing = input.scale.spacing, diagonal = input.scale.diagonal;
  const unsigned threads = static_cast<unsigned> (params_.general.threads);
  pcl::console::TicToc clock;

  clock.tic ();
  pcl::search::KdTree<pcl::PointNormal>::Ptr tree (new pcl::search::KdTree<pcl::PointNormal>);
  tree->setInputCloud (cloud);
  // Crease signs come from the normals' orientation (a ridge seen with flipped normals is a
  // valley): say so when they look unoriented, which no stage can detect by itself.
  // (Consistent normals give about 0 — only thin double-sided parts disagree —, random
  // signs about 0.5.)
  r.normal_sign_disagreement = normalSignDisagreement (*cloud, 16, 2000, tree);
  if (r.normalsLookUnoriented ()) {
    PCL_WARN ("[pcl_subsym::Pipeline] The normals look unoriented: %.0f %% of near-parallel neighbours have "
              "opposite signs. Orient them (pcl_subsym::orientNormalsConsistently) or set normals.recompute.\n",
              100.0 * r.normal_sign_disagreement);
    std::ostringstream msg;
    msg << "the normals look unoriented (" << r.normal_sign_disagreement
        << " of near-parallel neighbour pairs disagree in sign)";
    report ("normals", msg.str ());
  }
  r.curvature_radius = params_.curvature.radius_spacing * spacing;
  SignedCurvatureEstimation<pcl::PointNormal, pcl::PointNormal> curvature (threads);
  curvature.setInputCloud (cloud);
  curvature.setInputNormals (cloud);
  curvature.setSearchMethod (tree);
  curvature.setRadiusSearch (r.curvature_radius);
  r.curvature.reset (new pcl::PointCloud<SignedCurvature>);
  curvature.compute (*r.curvature);
  timings_.emplace_back ("curvature", clock.toc () / 1000.0);
  {
    std::size_t valid = 0;
    for (const auto& c : *r.curvature)
      valid += std::isfinite (c.kmax);
    std::ostringstream msg;
    msg << valid << " of " << r.curvature->size () << " points, radius " << r.curvature_radius << ", "
        << timings_.back ().second << " s";
    report ("curvature", msg.str ());
  }

  clock.tic ();
  r.neighbour_radius = params_.creases.neighbour_radius_spacing * spacing;
  CreaseSegmentation<pcl::PointNormal, pcl::PointNormal> creases;
  creases.setInputCloud (cloud);
  creases.setInputNormals (cloud);
  creases.setInputCurvature (r.curvature);
  creases.setSearchMethod (tree);
  creases.setRadius (r.neighbour_radius);
  creases.setNumberOfThreads (threads);
  creases.setHysteresisRatio (static_cast<float> (params_.creases.hysteresis));
  creases.setTracing (params_.creases.tracing);
  if (!input.polygons.empty ())
    creases.setInputPolygons (input.polygons);
  if (params_.creases.threshold > 0.0)
    creases.setCurvatureThreshold (static_cast<float> (params_.creases.threshold / diagonal));
  creases.extract (r.lines);
  r.line_kinds = creases.getLineKinds ();
  r.skeleton = creases.getSkeleton ();
  r.crease_threshold = creases.getUsedCurvatureThreshold ();
  timings_.emplace_back ("creases", clock.toc () / 1000.0);
  {
    std::ostringstream msg;
    msg << r.lines.size () << " lines, " << (r.skeleton ? r.skeleton->size () : 0)
        << " points, |kmax| >= " << r.crease_threshold << (params_.creases.threshold > 0.0 ? "" : " (automatic)")
        << ", " << timings_.back ().second << " s";
    report ("creases", msg.str ());
  }

  // Border lines: where the scanned surface ends (on a resampled cloud, where the
  // trimmed Poisson mesh ends, which is where the scan does).
  if (params_.creases.borders) {
    clock.tic ();
    BoundaryLines<pcl::PointNormal, pcl::PointNormal> borders;
    borders.setInputCloud (cloud);
    borders.setInputNormals (cloud);
    borders.setSearchMethod (tree);
    borders.setNumberOfThreads (threads);
    borders.setRadiusSearch (static_cast<float> (r.curvature_radius));
    borders.setAngleThreshold (static_cast<float> (params_.creases.border_angle_deg * M_PI / 180.0));
    CreaseSkeleton lines;
    borders.extract (lines);
    // The border lines' components are numbered 0, 1, ... in order: one line each.
    const std::size_t first_line = r.lines.size ();
    for (std::size_t i = 0; i < lines.size (); ++i) {
      const std::size_t line = first_line + static_cast<std::size_t> (lines.components[i]);
      if (line == r.lines.size ()) {
        r.lines.emplace_back ();
        r.line_kinds.push_back (0);
      }
      r.lines[line].indices.push_back (lines.indices[i]);
    }
    const std::size_t count = r.lines.size () - first_line;
    if (!lines.empty ()) {
      CreaseSkeleton merged = r.skeleton ? mergeSkeletons (*r.skeleton, lines) : lines;
      // The graph's lengths derive from the crease graph's radius, for both kinds of line.
      merged.radius = static_cast<float> (r.neighbour_radius);
      r.skeleton = std::make_shared<const CreaseSkeleton> (std::move (merged));
    }
    timings_.emplace_back ("borders", clock.toc () / 1000.0);
    std::ostringstream msg;
    msg << count << " lines, " << lines.size () << " points, " << timings_.back ().second << " s";
    report ("borders", msg.str ());
  }

  clock.tic ();
  if (r.skeleton && !r.skeleton->empty ()) {
    FeatureGraphExtraction extraction;
    extraction.setInputSkeleton (r.skeleton);
    extraction.setMinEdgeLength (static_cast<float> (params_.graph.min_edge_length_radii * r.neighbour_radius));
    // The graph resolves what the curvature fit resolves (its radius, not the thinning's).
    extraction.setResolution (static_cast<float> (r.curvature_radius));
    const double bridge = params_.graph.bridge_length_fit_radii * r.curvature_radius;
    extraction.setBridgeLength (bridge > 0.0 ? static_cast<float> (bridge) : -1.0f);
    const double merge = params_.graph.step_merge_fit_radii * r.curvature_radius;
    extraction.setStepMergeDistance (merge > 0.0 ? static_cast<float> (merge) : -1.0f);
    extraction.setCornerAngle (static_cast<float> (params_.graph.corner_angle_deg * M_PI / 180.0));
    extraction.compute (r.graph);
    r.min_edge_length = extraction.getUsedMinEdgeLength ();
  }
  timings_.emplace_back ("graph", clock.toc () / 1000.0);
  {
    std::ostringstream msg;
    msg << r.graph.nodes.size () << " nodes, " << r.graph.edges.size () << " edges, " << timings_.back ().second
        << " s";
    report ("graph", msg.str ());
  }
  return r;
}

namespace
{

GraphMatchingParameters
matchingParameters (const Parameters& p)
{
  GraphMatchingParameters m = p.matching;
  m.seed = static_cast<std::uint64_t> (p.general.seed);
  m.threads = p.general.threads;
  return m;
}

/** The matched crease points of an instance: every polyline point of its edges. */
void
collectCreasePoints (const FeatureGraph& g, const std::vector<int>& edges, DetectedInstance& inst)
{
  inst.crease_indices.clear ();
  inst.crease_positions.clear ();
  for (const int e : edges) {
    const auto& edge = g.edges[e];
    for (std::size_t k = 0; k < edge.polyline.size (); ++k) {
      inst.crease_positions.push_back (edge.polyline[k]);
      if (k < edge.indices.size () && edge.indices[k] >= 0)
        inst.crease_indices.push_back (edge.indices[k]);
    }
  }
  std::sort (inst.crease_indices.begin (), inst.crease_indices.end ());
  inst.crease_indices.erase (std::unique (inst.crease_indices.begin (), inst.crease_indices.end ()),
                             inst.crease_indices.end ());
}

/** Initial pose and coefficients of a partial shape: alternate the rigid fit of the
  * model's covered columns onto the observed ones and the (MAP-damped) least-squares
  * coefficients of those columns. */
void
initialFit (const SubspaceModel& model, const Eigen::Matrix3Xd& shape, const std::vector<int>& valid, double sigma,
            Eigen::Matrix4d& transform, Eigen::VectorXd& beta)
{
  const int d = model.getDimension ();
  const int m = static_cast<int> (valid.size ());
  Eigen::Matrix3Xd observed (3, m), mean (3, m);
  Eigen::MatrixXd basis (3 * m, d);
  for (int j = 0; j < m; ++j) {
    observed.col (j) = shape.col (valid[j]);
    mean.col (j) = model.getMean ().col (valid[j]);
    basis.middleRows (3 * j, 3) = model.getBasis ().middleRows (3 * valid[j], 3);
  }
  beta = Eigen::VectorXd::Zero (d);
  transform = estimateRigidTransform (mean, observed);
  if (d == 0)
    return;
  Eigen::MatrixXd normal = basis.transpose () * basis;
  for (int k = 0; k < d; ++k)
    normal (k, k) += sigma * sigma / std::max (model.getEigenvalues ()[k], 1e-300);
  const Eigen::LDLT<Eigen::MatrixXd> solver (normal);
  for (int it = 0; it < 10; ++it) {
    // Observed columns pulled back into the model frame.
    const Eigen::Matrix3d r = transform.topLeftCorner<3, 3> ();
    const Eigen::Vector3d t = transform.topRightCorner<3, 1> ();
    const Eigen::Matrix3Xd local = r.transpose () * (observed.colwise () - t);
    const Eigen::Matrix3Xd diff = local - mean;
    const Eigen::VectorXd rhs = basis.transpose () * Eigen::Map<const Eigen::VectorXd> (diff.data (), 3 * m);
    beta = solver.solve (rhs);
    Eigen::VectorXd fitted_v = Eigen::Map<const Eigen::VectorXd> (mean.data (), 3 * m) + basis * beta;
    const Eigen::Map<const Eigen::Matrix3Xd> fitted (fitted_v.data (), 3, m);
    transform = estimateRigidTransform (fitted, observed);
  }
}

/** A group on its way through the discrete stages: its model and complete instances,
  * and the arc-length samples of every match (the refinement fits the partial ones). */
struct PendingGroup
{
  DetectedGroup group;
  ArcLengthSamples samples;
};

/** Stage 6 on one graph-matching group: the arc-length samples, each composed with the
  * reference symmetry that fits it best, and the subspace model of the complete ones
  * with their T, β and Mahalanobis distances. False when the group has fewer than two
  * complete instances with finite samples, or its reference is not among them. */
bool
buildDiscreteGroup (const FeatureGraph& graph, const GraphMatchGroup& match, const ArcLengthParameters& arc,
                    const Parameters& params, PendingGroup& p)
{
  if (!computeArcLengthSamples (graph, match, arc, p.samples))
    throw StageError ("arc-length sampling failed on a graph-matching group");
  const ReferenceSymmetryAlignment aligned =
      alignToReferenceSymmetries (graph, match, p.samples, params.matching.max_length_ratio);
  p.group.rematched = aligned.rematched;
  p.group.symmetries = aligned.symmetries;
  SubspaceModel::ShapeList complete;
  std::vector<std::size_t> complete_shapes;
  for (std::size_t s = 0; s < p.samples.shapes.size (); ++s) {
    const int gi = p.samples.instances[s];
    const bool is_complete = gi < 0 || match.instances[gi].complete;
    if (is_complete && p.samples.shapes[s].allFinite ()) {
      complete.push_back (p.samples.shapes[s]);
      complete_shapes.push_back (s);
    }
  }
  if (complete.size () < 2 || complete_shapes.front () != 0)
    return false;
  detail::ModelSigma sigma;
  const auto model = detail::buildGroupModel (complete, params.subspace, "subspace model", sigma);
  p.group.sigma_floor = sigma.floor;
  p.group.sigma_estimate = sigma.estimate;
  p.group.sigma = sigma.value;
  p.group.model = model;
  p.group.dimension = model->getDimension ();
  p.group.eigenvalues = model->getEigenvalues ();
  p.group.all_eigenvalues = model->getAllEigenvalues ();
  p.group.match = match;
  for (std::size_t c = 0; c < complete_shapes.size (); ++c) {
    const std::size_t s = complete_shapes[c];
    DetectedInstance inst;
    inst.id = static_cast<int> (p.group.instances.size ());
    inst.graph_instance = p.samples.instances[s];
    inst.transform = model->getExampleTransforms ()[c];
    inst.coefficients = model->getExampleCoefficients ().col (static_cast<Eigen::Index> (c));
    inst.mahalanobis = model->mahalanobisDistanceAligned (model->getAlignedExamples ()[c]);
    inst.complete = true;
    inst.samples = p.samples.shapes[s];
    collectCreasePoints (
        graph, inst.graph_instance < 0 ? match.source_edges : match.instances[inst.graph_instance].edges, inst);
    p.group.instances.push_back (std::move (inst));
  }
  return true;
}

/** The refinement's target: the thinned crease points (at their crease centres when
  * known) with the cloud's normals; "we only use the previously extracted points of high
  * curvature". */
pcl::PointCloud<pcl::PointNormal>::Ptr
refinementTarget (const LoadedCloud& input, const FeatureResult& features)
{
  pcl::PointCloud<pcl::PointNormal>::Ptr creases (new pcl::PointCloud<pcl::PointNormal>);
  const CreaseSkeleton* skeleton = features.skeleton.get ();
  if (skeleton)
    for (std::size_t i = 0; i < skeleton->size (); ++i) {
      pcl::PointNormal q = (*input.cloud)[skeleton->indices[i]];
      const Eigen::Vector3f& pos =
          skeleton->centres.size () == skeleton->size () ? skeleton->centres[i] : skeleton->positions[i];
      q.x = pos.x ();
      q.y = pos.y ();
      q.z = pos.z ();
      creases->push_back (q);
    }
  return creases;
}

/** The crease points within twice the truncation distance of a placed model shape. */
pcl::PointCloud<pcl::PointNormal>::Ptr
creasesNear (const Eigen::Matrix3Xd& placed, const pcl::PointCloud<pcl::PointNormal>& creases,
             const pcl::KdTreeFLANN<pcl::PointNormal>& crease_tree, double trunc)
{
  std::vector<char> take (creases.size (), 0);
  pcl::Indices nn;
  std::vector<float> d2;
  for (Eigen::Index c = 0; c < placed.cols (); ++c) {
    pcl::PointNormal q;
    q.x = static_cast<float> (placed (0, c));
    q.y = static_cast<float> (placed (1, c));
    q.z = static_cast<float> (placed (2, c));
    if (crease_tree.radiusSearch (q, 2.0 * trunc, nn, d2) > 0)
      for (const auto i : nn)
        take[i] = 1;
  }
  pcl::PointCloud<pcl::PointNormal>::Ptr target (new pcl::PointCloud<pcl::PointNormal>);
  for (std::size_t i = 0; i < take.size (); ++i)
    if (take[i])
      target->push_back (creases[i]);
  return target;
}

/** Stage 7 on one partial match (shape, its finite columns valid): the fit of the group's
  * model to the crease points near it (SubspaceRegistration, Eq. 2), kept when the fitness
  * reaches subspace.min_fitness and both Mahalanobis distances are at most
  * subspace.max_mahalanobis: of the observed shape, and of the matched samples in the
  * fitted pose completed by the model (the first is blind to crease points beyond the
  * truncation distance; the second checks the graph match's own geometry). Returns
  * whether it was kept; inst is filled when it was, message says why either way (empty
  * when no fit ran). */
bool
refinePartialMatch (const DetectedGroup& group, const Eigen::Matrix3Xd& shape, const std::vector<int>& valid,
                    const pcl::PointCloud<pcl::PointNormal>& creases,
                    const pcl::KdTreeFLANN<pcl::PointNormal>& crease_tree, double trunc,
                    const Parameters::Subspace& params, DetectedInstance& inst, std::string& message)
{
  const SubspaceModel& model = *group.model;
  Eigen::Matrix4d guess;
  Eigen::VectorXd beta0;
  initialFit (model, shape, valid, group.sigma, guess, beta0);

  // The crease points near the placed initial shape.
  const pcl::PointCloud<pcl::PointNormal>::Ptr target =
      creasesNear (model.reconstruct (beta0, guess), creases, crease_tree, trunc);
  if (target->size () < 3)
    return false;

  SubspaceRegistration<pcl::PointXYZ, pcl::PointNormal> reg;
  reg.setModel (group.model);
  reg.setInputTarget (target);
  reg.setMaxCorrespondenceDistance (trunc);
  reg.setMaximumIterations (params.max_iterations);
  reg.setInitialCoefficients (beta0.cast<float> ());
  pcl::PointCloud<pcl::PointXYZ> fitted;
  reg.align (fitted, guess.cast<float> ());
  const SubspaceFitResult& fit = reg.getResult ();
  // The matched samples themselves in a pose, completed by the model there.
  auto sampleMahalanobis = [&] (const Eigen::Matrix4d& t, const Eigen::VectorXd& beta) {
    Eigen::Matrix3Xd observed = model.reconstruct (beta);
    const Eigen::Matrix3d rt = t.topLeftCorner<3, 3> ().transpose ();
    for (const int c : valid)
      observed.col (c) = rt * (shape.col (c) - t.topRightCorner<3, 1> ());
    return model.mahalanobisDistanceAligned (observed);
  };
  const double sample_mahalanobis =
      sampleMahalanobis (fit.transformation.cast<double> (), fit.coefficients.cast<double> ());
  const double mahalanobis = std::max (fit.observed_mahalanobis, sample_mahalanobis);
  const bool keep =
      std::isfinite (mahalanobis) && mahalanobis <= params.max_mahalanobis && fit.fitness >= params.min_fitness;
  {
    std::ostringstream msg;
    msg << valid.size () << " of " << shape.cols () << " samples matched, " << target->size () << " crease points, "
        << fit.iterations << " iterations" << (fit.converged ? "" : " (not converged)") << ", fitness " << fit.fitness
        << ", Mahalanobis " << fit.observed_mahalanobis << " (in span " << fit.mahalanobis
        << ", of the matched samples " << sample_mahalanobis << ") -> " << (keep ? "kept" : "rejected");
    message = msg.str ();
  }
  if (!keep)
    return false;
  inst.transform = fit.transformation.cast<double> ();
  inst.coefficients = fit.coefficients.cast<double> ();
  inst.mahalanobis = mahalanobis;
  inst.complete = false;
  inst.fitness = fit.fitness;
  inst.iterations = fit.iterations;
  inst.converged = fit.converged;
  inst.samples = shape;
  return true;
}

using detail::seconds;

} // namespace

DetectionResult
Pipeline::detectSymmetries (const LoadedCloud& input, const FeatureResult& features)
{
  pcl::console::TicToc clock;
  const FeatureGraph& graph = features.graph;

  // ------------------------------------------------------------ stage 5: matching
  clock.tic ();
  GraphMatchingResult matches;
  if (!graph.edges.empty ()) {
    GraphMatching matching;
    // Non-owning: the graph outlives this call.
    matching.setInputGraph (FeatureGraph::ConstPtr (&graph, [] (const FeatureGraph*) {}));
    matching.setParameters (matchingParameters (params_));
    if (!matching.compute (matches))
      throw StageError ("graph matching failed on the feature graph");
  }
  timings_.emplace_back ("matching", clock.toc () / 1000.0);
  {
    std::ostringstream msg;
    msg << matches.groups.size () << " groups";
    for (std::size_t i = 0; i < matches.groups.size (); ++i) {
      const auto& g = matches.groups[i];
      msg << (i ? ", " : " (") << g.source_edges.size () << " edges x " << g.num_complete << " complete + "
          << g.instances.size () + 1 - g.num_complete << " partial";
    }
    msg << (matches.groups.empty () ? "" : ")") << ", " << matches.statistics.seeds_evaluated << " seeds, "
        << matches.statistics.work << " work" << (matches.statistics.budget_exhausted ? " (budget exhausted)" : "")
        << ", " << seconds (timings_.back ().second);
    report ("matching", msg.str ());
  }
  return detectSymmetries (input, features, matches);
}

DetectionResult
Pipeline::detectSymmetries (const LoadedCloud& input, const FeatureResult& features, const GraphMatchingResult& matches)
{
  DetectionResult result;
  pcl::console::TicToc clock;
  const FeatureGraph& graph = features.graph;
  result.truncation_distance = params_.subspace.truncation_radii * features.neighbour_radius;
  result.matching = matches.statistics;

  // ------------------------------------------------------------ stage 6: discrete model
  clock.tic ();
  ArcLengthParameters arc;
  arc.samples_per_edge = params_.subspace.samples_per_edge;
  arc.include_nodes = true;
  arc.include_partial = true;
  arc.align_turning = params_.subspace.align_turning;
  arc.turning.end_margin = 2.0 * features.curvature_radius;
  std::vector<PendingGroup> pending;
  for (const auto& match : matches.groups) {
    PendingGroup p;
    if (buildDiscreteGroup (graph, match, arc, params_, p))
      pending.push_back (std::move (p));
    else
      ++result.groups_dropped;
  }
  timings_.emplace_back ("discrete_model", clock.toc () / 1000.0);
  {
    std::ostringstream msg;
    msg << pending.size () << " models";
    for (std::size_t i = 0; i < pending.size (); ++i) {
      const auto& g = pending[i].group;
      msg << (i ? "; " : " (") << "dimension " << g.dimension << " from " << g.instances.size () << " complete, "
          << pending[i].samples.column_edge.size () << " samples, " << g.symmetries << " reference symmetries, "
          << g.rematched << " matches composed with one, sigma " << g.sigma << " (floor " << g.sigma_floor
          << ", estimate " << g.sigma_estimate << "), eigenvalues";
      for (Eigen::Index k = 0; k < g.all_eigenvalues.size () && k < 4; ++k)
        msg << " " << g.all_eigenvalues[k];
    }
    msg << (pending.empty () ? "" : ")");
    if (result.groups_dropped)
      msg << ", " << result.groups_dropped << " groups dropped (< 2 complete instances)";
    msg << ", " << seconds (timings_.back ().second);
    report ("discrete_model", msg.str ());
  }

  // ------------------------------------------------------------ stage 7: refinement
  clock.tic ();
  const pcl::PointCloud<pcl::PointNormal>::Ptr creases = refinementTarget (input, features);
  pcl::KdTreeFLANN<pcl::PointNormal> crease_tree;
  if (!creases->empty ())
    crease_tree.setInputCloud (creases);
  const double trunc = result.truncation_distance;
  int tested = 0, accepted = 0;
  for (auto& p : pending) {
    DetectedGroup& group = p.group;
    for (std::size_t s = 0; s < p.samples.shapes.size (); ++s) {
      const int gi = p.samples.instances[s];
      if (gi < 0 || group.match.instances[gi].complete)
        continue;
      const Eigen::Matrix3Xd& shape = p.samples.shapes[s];
      std::vector<int> valid;
      for (Eigen::Index c = 0; c < shape.cols (); ++c)
        if (shape.col (c).allFinite ())
          valid.push_back (static_cast<int> (c));
      ++group.partial_tested;
      ++tested;
      DetectedInstance inst;
      std::string message;
      const bool keep =
          valid.size () >= 3 && !creases->empty () &&
          refinePartialMatch (group, shape, valid, *creases, crease_tree, trunc, params_.subspace, inst, message);
      if (!message.empty ())
        report ("refinement", "group " + std::to_string (result.groups.size ()) + " partial match " +
                                  std::to_string (gi) + ": " + message);
      if (!keep) {
        ++group.partial_rejected;
        continue;
      }
      ++accepted;
      inst.id = static_cast<int> (group.instances.size ());
      inst.graph_instance = gi;
      collectCreasePoints (graph, group.match.instances[gi].edges, inst);
      group.instances.push_back (std::move (inst));
    }
    group.id = static_cast<int> (result.groups.size ());
    result.groups.push_back (std::move (group));
  }
  int label = 0;
  for (auto& g : result.groups)
    for (auto& inst : g.instances)
      inst.label = ++label;
  timings_.emplace_back ("refinement", clock.toc () / 1000.0);
  {
    std::ostringstream msg;
    msg << tested << " partial matches fitted to " << creases->size () << " crease points (truncation " << trunc
        << "), " << accepted << " kept (Mahalanobis <= " << params_.subspace.max_mahalanobis << "), "
        << seconds (timings_.back ().second);
    report ("refinement", msg.str ());
  }
  return result;
}

} // namespace pcl_subsym
