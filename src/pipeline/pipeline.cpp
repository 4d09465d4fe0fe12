#include <pcl_subsym/search/kdtree.h>
#include <pcl_subsym/error.h>
#include <pcl_subsym/features/boundary_lines.h>
#include <pcl_subsym/features/crease_segmentation.h>
#include <pcl_subsym/features/signed_curvature.h>
#include <pcl_subsym/pipeline/pipeline.h>
#include <pcl_subsym/features/normal_orientation.h>
#include <pcl_subsym/subspace/discrete_samples.h>
#include <pcl_subsym/subspace/subspace_registration.h>
#include <pcl_subsym/order_statistics.h>

#include "pipeline_detail.h"

#include <pcl/console/time.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/search/kdtree.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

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

Features
Pipeline::computeFeatures (const LoadedCloud& input)
{
  Features r;
  const auto& cloud = input.cloud;
  const double spacing = input.scale.spacing, diagonal = input.scale.diagonal;
  const unsigned threads = static_cast<unsigned> (params_.general.threads);
  pcl::console::TicToc clock;

  clock.tic ();
  pcl_subsym::SearchKdTree<pcl::PointNormal>::Ptr tree (new pcl_subsym::SearchKdTree<pcl::PointNormal>);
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
  if (params_.creases.borders)
    addBorderLines (input, tree, r);
  buildGraph (r);
  return r;
}

std::size_t
Pipeline::addBorderLines (const LoadedCloud& input, const std::shared_ptr<pcl::search::Search<pcl::PointNormal>>& tree,
                          Features& r)
{
  const auto& cloud = input.cloud;
  pcl::console::TicToc clock;
  clock.tic ();
  BoundaryLines<pcl::PointNormal, pcl::PointNormal> borders;
  borders.setInputCloud (cloud);
  borders.setInputNormals (cloud);
  borders.setSearchMethod (tree);
  borders.setNumberOfThreads (static_cast<unsigned> (params_.general.threads));
  borders.setRadiusSearch (static_cast<float> (r.curvature_radius));
  borders.setAngleThreshold (static_cast<float> (params_.creases.border_angle_deg * M_PI / 180.0));
  borders.setClassifySides (params_.creases.border_sides);
  borders.setKeepOpenBorders (params_.creases.open_borders);
  CreaseSkeleton lines;
  borders.extract (lines);
  // An occluding edge is the ridge it hides: it takes the ridges' median kmax, so that
  // the matching compares it with the visible ridges of the other copies.
  {
    std::vector<float> ridge;
    if (r.skeleton)
      for (std::size_t i = 0; i < r.skeleton->size (); ++i)
        if (r.skeleton->kinds[i] > 0 && std::isfinite (r.skeleton->kmax[i]))
          ridge.push_back (r.skeleton->kmax[i]);
    float kmax = static_cast<float> (r.crease_threshold);
    if (!ridge.empty ()) {
      kmax = upperMedian (ridge);
    }
    for (std::size_t i = 0; i < lines.size (); ++i)
      if (lines.kinds[i] > 0)
        lines.kmax[i] = kmax;
  }
  // The border lines' components are numbered 0, 1, ... in order: one line each.
  const std::size_t first_line = r.lines.size ();
  for (std::size_t i = 0; i < lines.size (); ++i) {
    const std::size_t line = first_line + static_cast<std::size_t> (lines.components[i]);
    if (line == r.lines.size ()) {
      r.lines.emplace_back ();
      r.line_kinds.push_back (lines.kinds[i]);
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
  return (count);
}

void
Pipeline::buildGraph (Features& r)
{
  pcl::console::TicToc clock;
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

/** Sort v and drop its repeats. */
void
sortUnique (std::vector<int>& v)
{
  std::sort (v.begin (), v.end ());
  v.erase (std::unique (v.begin (), v.end ()), v.end ());
}

/** The graph edges of an instance and its matched crease points: every polyline point of
  * those edges. */
void
collectCreasePoints (const FeatureGraph& g, const std::vector<int>& edges, DiscreteInstance& inst)
{
  inst.graph_edges = edges;
  std::sort (inst.graph_edges.begin (), inst.graph_edges.end ());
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
  sortUnique (inst.crease_indices);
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
  DiscreteGroup group;
  ArcLengthSamples samples;
};

/** Stage 6 on one graph-matching group: the arc-length samples, each composed with the
  * reference symmetry that fits it best, and the subspace model of the complete ones
  * with their T, β and Mahalanobis distances. False when the group has fewer than two
  * complete instances with finite samples, or its reference is not among them. spacing is
  * the cloud's mean spacing, which sets the floor of the model's σ. */
bool
buildDiscreteGroup (const FeatureGraph& graph, const GraphMatchGroup& match, const ArcLengthParameters& arc,
                    const Parameters& params, double spacing, PendingGroup& p)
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
  const double sigma_floor = params.subspace.sigma_spacing * spacing *
                             std::sqrt (static_cast<double> (complete.front ().cols ()));
  const auto model = detail::buildGroupModel (complete, params.subspace, "subspace model", sigma, sigma_floor);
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
    DiscreteInstance inst;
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
refinementTarget (const LoadedCloud& input, const Features& features)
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
             const pcl_subsym::KdTree<pcl::PointNormal>& crease_tree, double trunc)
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

/** The fit of a group's model from an initial pose and coefficients to the crease points
  * near the shape placed there (SubspaceRegistration, Eq. 2). False, with no fit, when
  * fewer than three crease points lie near it; target_size is how many do. */
bool
fitModel (const DiscreteGroup& group, const Eigen::Matrix4d& guess, const Eigen::VectorXd& beta0,
          const pcl::PointCloud<pcl::PointNormal>& creases, const pcl_subsym::KdTree<pcl::PointNormal>& crease_tree,
          double trunc, int max_iterations, SubspaceFitResult& fit, std::size_t& target_size)
{
  const pcl::PointCloud<pcl::PointNormal>::Ptr target =
      creasesNear (group.model->reconstruct (beta0, guess), creases, crease_tree, trunc);
  target_size = target->size ();
  if (target->size () < 3)
    return false;
  SubspaceRegistration<pcl::PointXYZ, pcl::PointNormal> reg;
  reg.setModel (group.model);
  reg.setInputTarget (target);
  reg.setMaxCorrespondenceDistance (trunc);
  reg.setMaximumIterations (max_iterations);
  reg.setInitialCoefficients (beta0.cast<float> ());
  pcl::PointCloud<pcl::PointXYZ> fitted;
  reg.align (fitted, guess.cast<float> ());
  fit = reg.getResult ();
  return true;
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
refinePartialMatch (const DiscreteGroup& group, const Eigen::Matrix3Xd& shape, const std::vector<int>& valid,
                    const pcl::PointCloud<pcl::PointNormal>& creases,
                    const pcl_subsym::KdTree<pcl::PointNormal>& crease_tree, double trunc,
                    const Parameters::Subspace& params, DiscreteInstance& inst, std::string& message)
{
  const SubspaceModel& model = *group.model;
  Eigen::Matrix4d guess;
  Eigen::VectorXd beta0;
  initialFit (model, shape, valid, group.sigma, guess, beta0);
  SubspaceFitResult fit;
  std::size_t target_size = 0;
  if (!fitModel (group, guess, beta0, creases, crease_tree, trunc, params.max_iterations, fit, target_size))
    return false;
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
    msg << valid.size () << " of " << shape.cols () << " samples matched, " << target_size << " crease points, "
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

/** An edge end at a node: the edge, its kind and its unit tangent leaving the node. */
struct CornerEnd
{
  int edge = -1;
  int kind = 0;
  Eigen::Vector3d tangent = Eigen::Vector3d::Zero ();
};

/** A rigid frame at a graph corner: a node and two of its edge ends, origin the node, x the
  * first tangent, z = x × the second. Frames of two corners that agree in their ends'
  * kinds and in the angle between them give the rigid map of one corner onto the other. */
struct CornerFrame
{
  Eigen::Matrix4d frame = Eigen::Matrix4d::Identity ();
  int kind_a = 0, kind_b = 0;
  double angle = 0.0;
  /** Which side of the surface z points to: the sign of z · the mean normal there (0 when
    * the corner's plane is within 30° of perpendicular to the surface). A left corner of a
    * window maps onto a right one only by a rotation that turns the window inside out. */
  int side = 0;
};

/** The corner frames of a node over the edges use_edge allows: every ordered pair of its
  * edge ends whose tangents are at least min_angle from parallel and antiparallel (a
  * frame from almost parallel tangents has no reliable normal); normal is the surface's
  * unit normal there. */
std::vector<CornerFrame>
cornerFrames (const FeatureGraph& g, int node, const std::function<bool (int)>& use_edge, double min_angle,
              const Eigen::Vector3d& normal)
{
  std::vector<CornerEnd> ends;
  std::vector<int> edges = g.nodes[node].edges;
  sortUnique (edges);
  for (const int e : edges) {
    if (!use_edge (e))
      continue;
    const auto& edge = g.edges[e];
    for (const auto& end : edge.ends)
      if (end.node == node && end.tangent.squaredNorm () > 0.5f)
        ends.push_back ({e, edge.kind, end.tangent.cast<double> ().normalized ()});
  }
  std::vector<CornerFrame> frames;
  const Eigen::Vector3d origin = g.nodes[node].position.cast<double> ();
  for (std::size_t a = 0; a < ends.size (); ++a)
    for (std::size_t b = 0; b < ends.size (); ++b) {
      if (a == b)
        continue;
      const double angle = std::acos (std::clamp (ends[a].tangent.dot (ends[b].tangent), -1.0, 1.0));
      if (angle < min_angle || angle > M_PI - min_angle)
        continue;
      CornerFrame f;
      const Eigen::Vector3d x = ends[a].tangent;
      const Eigen::Vector3d z = x.cross (ends[b].tangent).normalized ();
      f.frame.block<3, 1> (0, 0) = x;
      f.frame.block<3, 1> (0, 1) = z.cross (x);
      f.frame.block<3, 1> (0, 2) = z;
      f.frame.block<3, 1> (0, 3) = origin;
      f.kind_a = ends[a].kind;
      f.kind_b = ends[b].kind;
      f.angle = angle;
      const double facing = z.dot (normal);
      f.side = facing > 0.5 ? 1 : facing < -0.5 ? -1 : 0;
      frames.push_back (f);
    }
  return frames;
}

/** Mark the crease points within the truncation distance of a shape's finite columns. */
void
claimCreasesNear (const Eigen::Matrix3Xd& shape, const pcl_subsym::KdTree<pcl::PointNormal>& crease_tree, double trunc,
                  std::vector<char>& claimed)
{
  pcl::Indices nn;
  std::vector<float> d2;
  for (Eigen::Index c = 0; c < shape.cols (); ++c) {
    if (!shape.col (c).allFinite ())
      continue;
    pcl::PointNormal q;
    q.getVector3fMap () = shape.col (c).cast<float> ();
    if (crease_tree.radiusSearch (q, trunc, nn, d2) > 0)
      for (const auto i : nn)
        claimed[i] = 1;
  }
}

/** A model placement on its way: the fit, and where its inlier crease points are. */
struct Placement
{
  SubspaceFitResult fit;
  Eigen::Matrix3Xd fitted;
  /** Per model sample: the nearest crease point within the truncation distance, or -1. */
  std::vector<int> nearest;
  double fitness = 0.0;
};

/** Stage 7, second part (not in the paper): instances the graph matching cannot see.
  * A window whose corner a hole or an occlusion removes has a graph of another topology
  * (its lines end in open nodes, its loop is cut), so no partial match covers enough of
  * the pattern for the refinement to try it. Here the group's model is placed at every
  * corner of the graph that no instance explains: a node and two of its unclaimed edge
  * ends, mapped onto every reference corner with the same edge kinds and the same angle
  * between them (within the matching's angle tolerance), the reference's pose and
  * coefficients carried along, unless it turns the pattern farther from every instance
  * than the instances' orientations spread (see max_turn below). A placement stands in
  * for a partial match, so it must cover as much of the pattern as one: min_coverage
  * (the larger of the refinement's min_fitness and the matching's min_overlap) of its
  * samples must reach a crease point, within twice the truncation distance before the
  * fit and within it, on a crease of the reference's kind there, after. Those that do are
  * fitted like a partial match (fitModel) and kept under the refinement's Mahalanobis
  * test (of the observed shape and of the coefficients) when their inlier crease points
  * are new: at most a quarter of them may belong to an instance already found (a pattern
  * found again, or shifted onto a neighbour, shares most of them; a new instance at most
  * a line with a neighbour). Kept placements are taken best fitness first, each claiming
  * its crease points and the edges it covers before the next is checked. Measured on the
  * facade's door, which the arched window's model fits upright at fitness 0.52 and upside
  * down at 0.73-0.86 (Mahalanobis 1.7-3.0): the coverage turns the first down, the
  * orientation the second. Returns the instances to append. */
std::vector<DiscreteInstance>
placeModel (const FeatureGraph& graph, const DiscreteGroup& group, const pcl::PointCloud<pcl::PointNormal>& creases,
            const pcl_subsym::KdTree<pcl::PointNormal>& crease_tree, const std::vector<int>& crease_index,
            const std::vector<int>& crease_kind, std::vector<char>& claimed_edge, std::vector<char>& claimed_crease,
            double trunc, double max_angle_difference, double min_coverage, const Parameters::Subspace& params,
            int& tried, int& fitted_count)
{
  std::vector<DiscreteInstance> found;
  tried = fitted_count = 0;
  if (!group.model || group.model->empty () || creases.empty () || group.instances.empty ())
    return found;
  // A placement stands in for a partial match, so a pattern that has none has no
  // placements either: one whose every part covering min_coverage of its edges is the
  // whole (two edges at the matching's 60 %). Such a pattern is also too simple to be
  // told from chance on a cluttered scan, where crease points lie within the truncation
  // distance of almost any placement.
  const auto source_edges = static_cast<double> (group.match.source_edges.size ());
  if (std::ceil (min_coverage * source_edges - 1e-9) >= source_edges)
    return found;
  const SubspaceModel& model = *group.model;
  const DiscreteInstance& ref = group.instances[0];
  constexpr double kMinCornerAngle = 20.0 * M_PI / 180.0;
  constexpr double kMaxClaimedFraction = 0.25;

  // The mean normal of the crease points near a node (each is the mean of the faces that
  // meet there, so their mean points out of the surface at a corner).
  const auto normalAt = [&] (int node) {
    pcl::PointNormal q;
    q.getVector3fMap () = graph.nodes[node].position;
    pcl::Indices nn;
    std::vector<float> d2;
    Eigen::Vector3d n = Eigen::Vector3d::Zero ();
    if (crease_tree.radiusSearch (q, trunc, nn, d2) > 0)
      for (const auto i : nn)
        if (std::isfinite (creases[i].normal_x))
          n += creases[i].getNormalVector3fMap ().cast<double> ();
    return n.norm () > 0.0 ? Eigen::Vector3d (n.normalized ()) : n;
  };
  // The kind of a crease point (0 when unknown).
  const auto kindOf = [&] (int i) { return static_cast<std::size_t> (i) < crease_kind.size () ? crease_kind[i] : 0; };
  // The crease points nearest to a position: at most k, within trunc, nearest first.
  const auto creasesAround = [&] (const Eigen::Vector3d& x, int k, pcl::Indices& nn) {
    pcl::PointNormal q;
    q.getVector3fMap () = x.cast<float> ();
    std::vector<float> d2;
    nn.clear ();
    if (crease_tree.nearestKSearch (q, k, nn, d2) <= 0)
      nn.clear ();
    std::size_t within = 0;
    while (within < nn.size () && d2[within] <= trunc * trunc)
      ++within;
    nn.resize (within);
  };

  // The reference's corners, over its own edges, and the kind of each of its samples.
  std::vector<char> is_source (graph.edges.size (), 0);
  for (const int e : group.match.source_edges)
    is_source[e] = 1;
  std::vector<CornerFrame> source_frames;
  for (const int n : group.match.source_nodes)
    for (const auto& f : cornerFrames (
             graph, n, [&] (int e) { return is_source[e] != 0; }, kMinCornerAngle, normalAt (n)))
      source_frames.push_back (f);
  std::vector<int> sample_kind (static_cast<std::size_t> (ref.samples.cols ()), 0);
  pcl::Indices near;
  for (Eigen::Index c = 0; c < ref.samples.cols (); ++c)
    if (ref.samples.col (c).allFinite ()) {
      creasesAround (ref.samples.col (c), 1, near);
      sample_kind[c] = near.empty () ? 0 : kindOf (near[0]);
    }
  if (source_frames.empty ())
    return found;
  // The crease point that supports sample c placed at x: of its k nearest within trunc,
  // the first of the kind the reference has there (any kind where either is unknown);
  // -1 when there is none.
  const auto supportingCrease = [&] (const Eigen::Vector3d& x, Eigen::Index c, int k) {
    creasesAround (x, k, near);
    for (const auto i : near)
      if (sample_kind[c] == 0 || kindOf (i) == 0 || kindOf (i) == sample_kind[c])
        return static_cast<int> (i);
    return -1;
  };

  // The orientations the group's instances show: a placement must turn by at most the
  // largest gap between an instance and its nearest (in rotation) other instance, plus
  // the angle tolerance, from some instance. Windows of a facade share one orientation,
  // so a placement that turns the pattern upside down onto a door is not one of them;
  // ornaments round a column are a few degrees apart, and the next one fits in the gap.
  const auto turnBetween = [] (const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
    return Eigen::AngleAxisd (a.transpose () * b).angle ();
  };
  double max_turn = 0.0;
  for (std::size_t i = 0; i < group.instances.size (); ++i) {
    double nearest = M_PI;
    for (std::size_t j = 0; j < group.instances.size (); ++j)
      if (j != i)
        nearest = std::min (nearest, turnBetween (group.instances[i].transform.topLeftCorner<3, 3> (),
                                                  group.instances[j].transform.topLeftCorner<3, 3> ()));
    max_turn = std::max (max_turn, nearest);
  }
  max_turn += max_angle_difference;
  const auto nearestTurn = [&] (const Eigen::Matrix3d& r) {
    double nearest = M_PI;
    for (const auto& inst : group.instances)
      nearest = std::min (nearest, turnBetween (inst.transform.topLeftCorner<3, 3> (), r));
    return nearest;
  };

  // Candidate poses: every unexplained corner onto every compatible reference corner.
  struct Candidate
  {
    Eigen::Matrix4d pose;
    double support = 0.0;
    Eigen::Vector3d centre;
  };
  std::vector<Candidate> candidates;
  const Eigen::Matrix3Xd reference_shape = model.reconstruct (ref.coefficients);
  // The fraction of a placed shape's samples with a supporting crease point among their
  // few nearest (a ridge and the valley beside it are often closer than trunc, so not
  // only the nearest one is looked at).
  const auto support = [&] (const Eigen::Matrix3Xd& placed) {
    int supported = 0;
    for (Eigen::Index c = 0; c < placed.cols (); ++c)
      supported += supportingCrease (placed.col (c), c, 4) >= 0;
    return static_cast<double> (supported) / static_cast<double> (std::max<Eigen::Index> (placed.cols (), 1));
  };
  for (std::size_t n = 0; n < graph.nodes.size (); ++n) {
    bool open = false;
    for (const int e : graph.nodes[n].edges)
      open = open || claimed_edge[e] == 0;
    if (!open)
      continue;
    const auto frames = cornerFrames (
        graph, static_cast<int> (n), [&] (int e) { return claimed_edge[e] == 0; }, kMinCornerAngle,
        normalAt (static_cast<int> (n)));
    for (const auto& t : frames)
      for (const auto& s : source_frames) {
        if (t.kind_a != s.kind_a || t.kind_b != s.kind_b || std::abs (t.angle - s.angle) > max_angle_difference ||
            t.side * s.side < 0)
          continue;
        ++tried;
        Candidate c;
        c.pose = t.frame * s.frame.inverse () * ref.transform;
        if (nearestTurn (c.pose.topLeftCorner<3, 3> ()) > max_turn)
          continue;
        const Eigen::Matrix3Xd placed =
            (c.pose.topLeftCorner<3, 3> () * reference_shape).colwise () + c.pose.topRightCorner<3, 1> ();
        c.support = support (placed);
        if (c.support < min_coverage)
          continue;
        c.centre = placed.rowwise ().mean ();
        candidates.push_back (c);
      }
  }
  std::stable_sort (candidates.begin (), candidates.end (),
                    [] (const Candidate& a, const Candidate& b) { return a.support > b.support; });

  // Fit them, skipping a pose close to one already fitted (the same corner through
  // another pair of its ends, or a neighbouring node of the same corner).
  std::vector<Placement> kept;
  std::vector<Candidate> done;
  for (const auto& c : candidates) {
    if (params.max_placements > 0 && fitted_count >= params.max_placements)
      break;
    bool seen = false;
    for (const auto& d : done) {
      if ((c.centre - d.centre).norm () <= trunc &&
          turnBetween (c.pose.topLeftCorner<3, 3> (), d.pose.topLeftCorner<3, 3> ()) <= max_angle_difference) {
        seen = true;
        break;
      }
    }
    if (seen)
      continue;
    done.push_back (c);
    ++fitted_count;
    Placement p;
    std::size_t target_size = 0;
    if (!fitModel (group, c.pose, ref.coefficients, creases, crease_tree, trunc, params.max_iterations, p.fit,
                   target_size))
      continue;
    // Both distances, as for a partial match: of the observed shape, and of the fitted
    // coefficients themselves (a fit far outside the examples' span that the residuals
    // happen to pull back in is still far outside).
    const double mahalanobis = std::max (p.fit.observed_mahalanobis, p.fit.mahalanobis);
    if (!std::isfinite (mahalanobis) || mahalanobis > params.max_mahalanobis || p.fit.fitness < min_coverage)
      continue;
    p.fitted = model.reconstruct (p.fit.coefficients.cast<double> (), p.fit.transformation.cast<double> ());
    p.nearest.assign (static_cast<std::size_t> (p.fitted.cols ()), -1);
    // Inliers: samples whose nearest crease point is within trunc and of the kind the
    // reference has there (a pose that swaps ridges and valleys, e.g. a window turned
    // inside out, fits the positions but not the kinds).
    int inliers = 0;
    for (Eigen::Index col = 0; col < p.fitted.cols (); ++col) {
      p.nearest[col] = supportingCrease (p.fitted.col (col), col, 1);
      inliers += p.nearest[col] >= 0;
    }
    p.fitness = static_cast<double> (inliers) / static_cast<double> (std::max<Eigen::Index> (p.fitted.cols (), 1));
    if (p.fitness >= min_coverage)
      kept.push_back (std::move (p));
  }
  std::stable_sort (kept.begin (), kept.end (), [] (const Placement& a, const Placement& b) {
    return a.fitness != b.fitness ? a.fitness > b.fitness
                                  : std::max (a.fit.observed_mahalanobis, a.fit.mahalanobis) <
                                        std::max (b.fit.observed_mahalanobis, b.fit.mahalanobis);
  });

  for (auto& p : kept) {
    int inliers = 0, taken = 0;
    for (const int k : p.nearest)
      if (k >= 0) {
        ++inliers;
        taken += claimed_crease[k] != 0;
      }
    if (inliers == 0 || static_cast<double> (taken) > kMaxClaimedFraction * inliers)
      continue;
    if (nearestTurn (p.fit.transformation.topLeftCorner<3, 3> ().cast<double> ()) > max_turn)
      continue;
    DiscreteInstance inst;
    inst.graph_instance = DiscreteInstance::kModelPlacement;
    inst.transform = p.fit.transformation.cast<double> ();
    inst.coefficients = p.fit.coefficients.cast<double> ();
    inst.mahalanobis = std::max (p.fit.observed_mahalanobis, p.fit.mahalanobis);
    inst.complete = false;
    inst.fitness = p.fitness;
    inst.iterations = p.fit.iterations;
    inst.converged = p.fit.converged;
    // Samples where the fitted model meets a crease point, at that point (as a partial
    // match has them: observed positions, NaN where nothing was seen).
    inst.samples = Eigen::Matrix3Xd::Constant (3, p.fitted.cols (), std::numeric_limits<double>::quiet_NaN ());
    for (Eigen::Index col = 0; col < p.fitted.cols (); ++col)
      if (p.nearest[col] >= 0)
        inst.samples.col (col) = creases[p.nearest[col]].getVector3fMap ().cast<double> ();
    // The unclaimed edges it covers: at least half of their polyline within the
    // truncation distance of a fitted sample.
    std::vector<int> edges;
    for (std::size_t e = 0; e < graph.edges.size (); ++e) {
      if (claimed_edge[e])
        continue;
      const auto& line = graph.edges[e].polyline;
      std::size_t near = 0;
      for (const auto& x : line)
        if (((p.fitted.colwise () - x.cast<double> ()).colwise ().squaredNorm ().minCoeff ()) <= trunc * trunc)
          ++near;
      if (!line.empty () && 2 * near >= line.size ())
        edges.push_back (static_cast<int> (e));
    }
    collectCreasePoints (graph, edges, inst);
    // Its crease points: those of its edges and the crease points its samples reached.
    for (const int k : p.nearest)
      if (k >= 0)
        inst.crease_indices.push_back (crease_index[k]);
    sortUnique (inst.crease_indices);
    for (const int e : edges)
      claimed_edge[e] = 1;
    claimCreasesNear (p.fitted, crease_tree, trunc, claimed_crease);
    found.push_back (std::move (inst));
  }
  return found;
}

/** Group merging (not in the paper): the matching finds one group per pattern, and the
  * same repeated parts matched on two patterns (a tile's whole outline on three copies,
  * its inner corner on four others; a key's outline, and a corner of the wider keys whose
  * hole broke their outline) make two groups with models from a few examples each. Group
  * gi's model is placed at the corners of each later group's instances alone (every other
  * edge taken, the crease points of every other group taken); where its placements cover
  * every one of that group's instances, with the same tests a placement passes anywhere,
  * the later group is the same parts: its instances give way to the placements, and it is
  * emptied. A later group only partly explained stays as it was. */
void
mergeLaterGroups (const FeatureGraph& graph, std::vector<DiscreteGroup>& groups, std::size_t gi,
                  const pcl::PointCloud<pcl::PointNormal>& creases,
                  const pcl_subsym::KdTree<pcl::PointNormal>& crease_tree, const std::vector<int>& crease_index,
                  const std::vector<int>& crease_kind, std::vector<std::vector<char>>& group_creases, double trunc,
                  double max_angle_difference, double min_coverage, const Parameters::Subspace& params, int& merged,
                  const std::function<void (const std::string&)>& report)
{
  DiscreteGroup& g = groups[gi];
  for (std::size_t hi = gi + 1; hi < groups.size (); ++hi) {
    DiscreteGroup& h = groups[hi];
    if (h.instances.empty ())
      continue;
    std::vector<char> edges (graph.edges.size (), 1), taken (creases.size (), 0);
    for (const auto& inst : h.instances)
      for (const int e : inst.graph_edges)
        edges[e] = 0;
    for (std::size_t k = 0; k < groups.size (); ++k)
      if (k != hi)
        for (std::size_t c = 0; c < taken.size (); ++c)
          taken[c] = taken[c] || group_creases[k][c];
    int tried = 0, fitted = 0;
    std::vector<DiscreteInstance> found = placeModel (graph, g, creases, crease_tree, crease_index, crease_kind, edges,
                                                      taken, trunc, max_angle_difference, min_coverage, params,
                                                      tried, fitted);
    std::size_t covered = 0;
    for (const auto& inst : h.instances) {
      bool hit = false;
      for (const auto& p : found)
        for (const int e : p.graph_edges)
          hit = hit || std::binary_search (inst.graph_edges.begin (), inst.graph_edges.end (), e);
      covered += hit;
    }
    if (!found.empty ()) {
      std::ostringstream msg;
      msg << "group " << gi << " placed at group " << hi << "'s " << h.instances.size () << " instances: " << tried
          << " corners tried, " << fitted << " fitted, " << found.size () << " kept, covering " << covered << " -> "
          << (covered == h.instances.size () ? "merged" : "kept apart");
      report (msg.str ());
    }
    if (found.empty () || covered != h.instances.size ())
      continue;
    for (auto& inst : found) {
      inst.id = static_cast<int> (g.instances.size ());
      claimCreasesNear (detail::instanceOutline (g, inst), crease_tree, trunc, group_creases[gi]);
      g.instances.push_back (std::move (inst));
      ++g.placed;
    }
    h.instances.clear ();
    std::fill (group_creases[hi].begin (), group_creases[hi].end (), 0);
    ++merged;
  }
}

using detail::seconds;

} // namespace

DiscreteDetection
Pipeline::detectSymmetries (const LoadedCloud& input, const Features& features)
{
  return (detectSymmetries (input, features, matchGraph (features)));
}

GraphMatchingResult
Pipeline::matchGraph (const Features& features)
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
  return (matches);
}

DiscreteDetection
Pipeline::detectSymmetries (const LoadedCloud& input, const Features& features, const GraphMatchingResult& matches)
{
  DiscreteDetection result;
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
    if (buildDiscreteGroup (graph, match, arc, params_, input.scale.spacing, p))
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
  pcl_subsym::KdTree<pcl::PointNormal> crease_tree;
  if (!creases->empty ())
    crease_tree.setInputCloud (creases);
  const double trunc = result.truncation_distance;
  int tested = 0, accepted = 0;
  for (auto& p : pending) {
    DiscreteGroup& group = p.group;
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
      DiscreteInstance inst;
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
  // Instances no graph match found: the groups' models placed at unexplained corners.
  int placements_tried = 0, placements_fitted = 0, placed = 0, merged = 0;
  if (params_.subspace.place_model && !creases->empty () && !result.groups.empty ()) {
    std::vector<char> claimed_edge (graph.edges.size (), 0), claimed_crease (creases->size (), 0);
    // The crease points each group's instances claim, kept apart for the merging below.
    std::vector<std::vector<char>> group_creases (result.groups.size (), std::vector<char> (creases->size (), 0));
    for (std::size_t gi = 0; gi < result.groups.size (); ++gi)
      for (const auto& inst : result.groups[gi].instances) {
        for (const int e : inst.graph_edges)
          claimed_edge[e] = 1;
        claimCreasesNear (detail::instanceOutline (result.groups[gi], inst), crease_tree, trunc, group_creases[gi]);
      }
    for (const auto& c : group_creases)
      for (std::size_t k = 0; k < c.size (); ++k)
        claimed_crease[k] = claimed_crease[k] || c[k];
    std::vector<int> crease_index (creases->size (), -1), crease_kind (creases->size (), 0);
    if (features.skeleton && features.skeleton->size () == creases->size ()) {
      crease_index = features.skeleton->indices;
      if (features.skeleton->kinds.size () == creases->size ())
        crease_kind = features.skeleton->kinds;
    }
    const double max_angle = params_.matching.max_angle_difference_deg * M_PI / 180.0;
    for (std::size_t gi = 0; gi < result.groups.size (); ++gi) {
      DiscreteGroup& g = result.groups[gi];
      int tried_g = 0, fitted_g = 0;
      auto found = placeModel (graph, g, *creases, crease_tree, crease_index, crease_kind, claimed_edge, claimed_crease,
                               trunc, max_angle, std::max (params_.subspace.min_fitness, params_.matching.min_overlap),
                               params_.subspace, tried_g, fitted_g);
      placements_tried += tried_g;
      placements_fitted += fitted_g;
      for (auto& inst : found) {
        inst.id = static_cast<int> (g.instances.size ());
        std::ostringstream msg;
        double worst = 0.0;
        for (const auto& x : g.instances)
          worst = std::max (worst, x.mahalanobis);
        msg << "group " << g.id << " model placement " << inst.id << ": fitness " << inst.fitness << ", Mahalanobis "
            << inst.mahalanobis << " (instances' worst " << worst << "), " << inst.iterations << " iterations, "
            << inst.graph_edges.size () << " graph edges -> kept";
        report ("refinement", msg.str ());
        g.instances.push_back (std::move (inst));
        ++g.placed;
        ++placed;
      }
      if (params_.subspace.merge_groups)
        mergeLaterGroups (graph, result.groups, gi, *creases, crease_tree, crease_index, crease_kind, group_creases,
                          trunc, max_angle, std::max (params_.subspace.min_fitness, params_.matching.min_overlap),
                          params_.subspace, merged, [this] (const std::string& msg) { report ("refinement", msg); });
    }
    // Merged groups are empty: drop them and number the rest in order.
    result.groups.erase (std::remove_if (result.groups.begin (), result.groups.end (),
                                         [] (const DiscreteGroup& g) { return g.instances.empty (); }),
                         result.groups.end ());
    for (std::size_t gi = 0; gi < result.groups.size (); ++gi)
      result.groups[gi].id = static_cast<int> (gi);
  }
  int label = 0;
  for (auto& g : result.groups)
    for (auto& inst : g.instances)
      inst.label = ++label;
  timings_.emplace_back ("refinement", clock.toc () / 1000.0);
  {
    std::ostringstream msg;
    msg << tested << " partial matches fitted to " << creases->size () << " crease points (truncation " << trunc
        << "), " << accepted << " kept (Mahalanobis <= " << params_.subspace.max_mahalanobis
        << "); model placements: " << placements_tried << " corners tried, " << placements_fitted << " fitted, "
        << placed << " kept" << (merged ? ", " + std::to_string (merged) + " groups merged into earlier ones" : "")
        << ", " << seconds (timings_.back ().second);
    report ("refinement", msg.str ());
  }
  return result;
}

} // namespace pcl_subsym
