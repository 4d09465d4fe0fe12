/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Pipeline stages 8–9 and the labels: dense regions, dense correspondences by the
 * thin-plate warp of the reference region onto every instance, the dense subspace model,
 * and labels.pcd's rows (see pipeline.h).
 */
#include <pcl_subsym/search/kdtree.h>
#include <pcl_subsym/error.h>
#include <pcl_subsym/dense/instance_regions.h>
#include <pcl_subsym/dense/region_alignment.h>
#include <pcl_subsym/dense/smooth_segments.h>
#include <pcl_subsym/dense/tps_warper.h>
#include <pcl_subsym/pipeline/pipeline.h>
#include <pcl_subsym/subspace/subspace_model.h>
#include <pcl_subsym/order_statistics.h>

#include "pipeline_detail.h"

#include <pcl/common/common.h>
#include <pcl/common/io.h>
#include <pcl/common/transforms.h>
#include <pcl/console/time.h>
#include <pcl/kdtree/kdtree_flann.h>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>
#include <utility>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace pcl_subsym
{

namespace
{

using detail::instanceOutline;
using detail::seconds;

/** The map into a cloud's principal frame: its centroid to the origin, its axes of
  * largest to smallest spread onto x, y, z (a right-handed rotation). */
Eigen::Affine3d
principalFrame (const pcl::PointCloud<pcl::PointNormal>& cloud)
{
  Eigen::Affine3d frame = Eigen::Affine3d::Identity ();
  if (cloud.size () < 3)
    return frame;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero ();
  for (const auto& p : cloud)
    mean += p.getVector3fMap ().cast<double> ();
  mean /= static_cast<double> (cloud.size ());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
  for (const auto& p : cloud) {
    const Eigen::Vector3d d = p.getVector3fMap ().cast<double> () - mean;
    cov += d * d.transpose ();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es (cov);
  if (es.info () != Eigen::Success)
    return frame;
  Eigen::Matrix3d axes = es.eigenvectors ().rowwise ().reverse (); // largest first
  axes.col (2) = axes.col (0).cross (axes.col (1));
  frame.linear () = axes.transpose ();
  frame.translation () = -(axes.transpose () * mean);
  return frame;
}

/** The positions of a cloud as a 3×n shape. */
Eigen::Matrix3Xd
positions (const pcl::PointCloud<pcl::PointNormal>& cloud)
{
  Eigen::Matrix3Xd x (3, static_cast<Eigen::Index> (cloud.size ()));
  for (std::size_t i = 0; i < cloud.size (); ++i)
    x.col (static_cast<Eigen::Index> (i)) = cloud[i].getVector3fMap ().cast<double> ();
  return x;
}

/** Closest point to y on a polyline (of Eigen::Vector3d or Eigen::Vector3f points). */
template <typename Point>
Eigen::Vector3d
closestOnPolyline (const std::vector<Point>& line, const Eigen::Vector3d& y, double* distance = nullptr)
{
  Eigen::Vector3d best = line.front ().template cast<double> ();
  double best_d2 = (y - best).squaredNorm ();
  for (std::size_t k = 1; k < line.size (); ++k) {
    const Eigen::Vector3d a = line[k - 1].template cast<double> (), ab = line[k].template cast<double> () - a;
    const double len2 = ab.squaredNorm ();
    const double t = len2 > 0.0 ? std::clamp ((y - a).dot (ab) / len2, 0.0, 1.0) : 0.0;
    const Eigen::Vector3d q = a + t * ab;
    const double d2 = (y - q).squaredNorm ();
    if (d2 < best_d2) {
      best_d2 = d2;
      best = q;
    }
  }
  if (distance)
    *distance = std::sqrt (best_d2);
  return best;
}

/** Sliding boundary constraints: the discrete matches put corresponding points at equal
  * normalised arc length along corresponding crease edges, which is right only where an
  * edge stretches uniformly (a window's rim edge runs over straight sides and an arch
  * that scale differently with the window's width and height). Each target that lies
  * inside one of the instance's matched edges is instead slid along that edge to the
  * point nearest to where the current thin-plate warp (boundary + regulariser, λ_d = 0)
  * takes its source; targets at the edges' end nodes stay. So the warp, not arc length,
  * decides the correspondence along each edge: a curve-to-curve ICP under the thin-plate
  * prior. */
class SlidingTargets
{
public:
  SlidingTargets (const std::vector<std::vector<Eigen::Vector3d>>& lines, const Eigen::Matrix3Xd& targets,
                  double node_tolerance)
    : lines_ (lines), line_of_ (static_cast<std::size_t> (targets.cols ()), -1)
  {
    for (Eigen::Index c = 0; c < targets.cols (); ++c) {
      double best = std::numeric_limits<double>::infinity ();
      for (std::size_t l = 0; l < lines_.size (); ++l) {
        if (lines_[l].size () < 2)
          continue;
        double d;
        closestOnPolyline (lines_[l], targets.col (c), &d);
        if (d < best) {
          best = d;
          line_of_[c] = static_cast<int> (l);
        }
      }
      const int l = line_of_[c];
      if (l >= 0 && ((targets.col (c) - lines_[l].front ()).norm () <= node_tolerance ||
                     (targets.col (c) - lines_[l].back ()).norm () <= node_tolerance))
        line_of_[c] = -1; // a node: fixed
    }
  }

  /** Slide every sliding target to its edge's point nearest to warped.col (c). */
  void
  slide (const Eigen::Matrix3Xd& warped, Eigen::Matrix3Xd& targets) const
  {
    for (Eigen::Index c = 0; c < targets.cols (); ++c)
      if (line_of_[c] >= 0)
        targets.col (c) = closestOnPolyline (lines_[line_of_[c]], warped.col (c));
  }

private:
  const std::vector<std::vector<Eigen::Vector3d>>& lines_;
  std::vector<int> line_of_;
};

pcl::PointCloud<pcl::PointNormal>::Ptr
subset (const pcl::PointCloud<pcl::PointNormal>& cloud, const std::vector<int>& indices)
{
  pcl::PointCloud<pcl::PointNormal>::Ptr out (new pcl::PointCloud<pcl::PointNormal>);
  pcl::copyPointCloud (cloud, indices, *out);
  return out;
}

/** The nearest point to q on the crease polylines of an instance's matched edges. */
Eigen::Vector3d
nearestOnEdges (const FeatureGraph& graph, const std::vector<int>& edges, const Eigen::Vector3d& q)
{
  double best = std::numeric_limits<double>::infinity ();
  Eigen::Vector3d arg = q;
  for (const int e : edges) {
    if (e < 0 || e >= static_cast<int> (graph.edges.size ()) || graph.edges[e].polyline.empty ())
      continue;
    double d = 0.0;
    const Eigen::Vector3d z = closestOnPolyline (graph.edges[e].polyline, q, &d);
    if (d < best) {
      best = d;
      arg = z;
    }
  }
  return arg;
}

/** An instance's crease samples as the group's discrete model reconstructs them,
  * T (b0 + B β) with (T, β) its projection, each put back onto the nearest point of the
  * instance's own matched crease lines. The model keeps what the instances share; what
  * it drops is each instance's sampling noise along its creases (where its nodes and
  * thinned crease points fell), which the warp would otherwise carry into the dense map;
  * the snap removes the reconstruction's residual across the crease. Instances with
  * uncovered (NaN) columns keep their raw samples. */
Eigen::Matrix3Xd
modelBoundary (const DenseGroup& g, const FeatureGraph& graph, const DenseInstance& x)
{
  if (!g.model || g.model->empty () || !x.samples.allFinite () ||
      static_cast<std::size_t> (x.samples.cols ()) != g.model->getNumberOfPoints ())
    return x.samples;
  const SubspaceModel::Projection p = g.model->project (x.samples);
  Eigen::Matrix3Xd y = g.model->reconstruct (p.coefficients, p.transformation);
  if (!y.allFinite ())
    return x.samples;
  const auto& edges = x.graph_edges;
  for (Eigen::Index c = 0; c < y.cols (); ++c)
    y.col (c) = nearestOnEdges (graph, edges, y.col (c));
  return y;
}

/** Diagonal of the bounding box of a 3×n shape's columns. */
double
extent (const Eigen::Matrix3Xd& x)
{
  return x.cols () ? (x.rowwise ().maxCoeff () - x.rowwise ().minCoeff ()).norm () : 0.0;
}

/** The warp's boundary constraints, checked against the two regions (alignRegion,
  * fitRegionAffine).
  * - Pose. A match of a few edges pairs edges correctly but may pair the wrong corners
  *   of two windows; when it turns the reference by more than the matching's 10°, the
  *   regions' own rigid fit decides, and if it chooses another pose, `to` becomes the
  *   reference samples `from` mapped onto the instance (below). A match that keeps the
  *   reference's orientation is the smallest turn there is, and is left as it is.
  * - Reach. Samples of a fragment (a corner, one bar) pin the warp near the fragment
  *   only; beyond it the warp extrapolates, and where the copies differ in size the
  *   far side lands beyond the data term's truncation. When the samples span less than
  *   half the reference region's bounding-box diagonal, or the pose was replaced, 64
  *   points of the reference region (an even stride over its rows) are added as
  *   constraints, mapped onto the instance.
  * Mapped means: moved by the affine map of the regions from the pose (fitRegionAffine),
  * then onto the nearest instance point.
  * \return true when the pose was replaced */
bool
regionBoundary (const pcl::PointCloud<pcl::PointNormal>& source,
                const pcl::PointCloud<pcl::PointNormal>::ConstPtr& target_ptr, Eigen::Matrix3Xd& from,
                Eigen::Matrix3Xd& to)
{
  const auto& target = *target_ptr;
  constexpr double kSamePose = 10.0 * M_PI / 180.0;
  constexpr int kRegionConstraints = 64;
  if (target.empty () || source.empty ())
    return false;
  Eigen::Matrix4d pose = from.cols () >= 3 ? estimateRigidTransform (from, to) : Eigen::Matrix4d::Identity ().eval ();
  if (!pose.allFinite ())
    pose.setIdentity ();
  RegionAlignmentParameters ap;
  Eigen::Vector4f lo, hi;
  pcl::getMinMax3D (source, lo, hi);
  const double diagonal = (hi - lo).head<3> ().norm ();
  ap.truncation = 0.1 * diagonal; // the copies' own variation is within it
  bool reposed = false;
  if (rotationBetween (pose, Eigen::Matrix4d::Identity ()) > kSamePose) {
    const RegionAlignment aligned = alignRegion (source, target, pose, ap);
    if (aligned.chosen != 0 && rotationBetween (aligned.pose.transform, aligned.starts[0].transform) > kSamePose) {
      pose = aligned.pose.transform;
      reposed = true;
    }
  }
  const bool fragment = extent (from) < 0.5 * diagonal;
  if (!reposed && !fragment)
    return false;
  ap.iterations = 50; // point-to-point affine steps settle slowly along a stretch
  const Eigen::Matrix4d map = fitRegionAffine (source, target, pose, ap);
  pcl_subsym::KdTree<pcl::PointNormal> tree;
  tree.setInputCloud (target_ptr); // the instance's own cloud, not a copy
  pcl::Indices nn (1);
  std::vector<float> d2 (1);
  auto onto = [&] (const Eigen::Vector3d& x) {
    pcl::PointNormal q;
    q.getVector3fMap () = (map.topLeftCorner<3, 3> () * x + map.topRightCorner<3, 1> ()).cast<float> ();
    return tree.nearestKSearch (q, 1, nn, d2) == 1 ? target[nn[0]].getVector3fMap ().cast<double> ().eval ()
                                                   : q.getVector3fMap ().cast<double> ().eval ();
  };
  if (reposed)
    for (Eigen::Index c = 0; c < from.cols (); ++c)
      to.col (c) = onto (from.col (c));
  const Eigen::Index n = from.cols (), extra = std::min<Eigen::Index> (kRegionConstraints, source.size ());
  from.conservativeResize (3, n + extra);
  to.conservativeResize (3, n + extra);
  const double step = static_cast<double> (source.size ()) / static_cast<double> (extra);
  for (Eigen::Index k = 0; k < extra; ++k) {
    from.col (n + k) = source[static_cast<std::size_t> (k * step)].getVector3fMap ().cast<double> ();
    to.col (n + k) = onto (from.col (n + k));
  }
  return reposed;
}

/** Warp a group's reference region (source, given in its principal frame to_local, see
  * principalFrame) onto one instance's region: boundary
  * constraints from the sample columns both have (modelBoundary unless
  * dense.model_boundary is off; slid along the instance's matched
  * crease edges, see SlidingTargets), then the annealed thin-plate warp; every point of
  * the instance then corresponds to the reference point whose warp lands nearest to it
  * (dense_reference) and, between the reference's points, to that point moved by one
  * Newton step of inverting the warp (dense_uvw).
  * Fills the instance's dense_reference and warp figures and the warped reference shape
  * (all in the cloud's frame).
  * \return false when the warp failed (the instance keeps no correspondences). */
bool
warpReferenceOnto (const pcl::PointCloud<pcl::PointNormal>& cloud, const Features& features,
                   const Parameters::Dense& dense, const DenseGroup& g,
                   const pcl::PointCloud<pcl::PointNormal>::ConstPtr& source, const Eigen::Affine3d& to_local,
                   DenseInstance& inst, Eigen::Matrix3Xd& warped_shape, bool* reposed = nullptr)
{
  if (reposed)
    *reposed = false;
  // The warp runs in the reference region's principal frame (to_local; source is already
  // in it): the warper's grid is axis-aligned, and a region lying at a slant to the file's
  // axes would fill a box of cells its surface never reaches (a rotated facade: 3 times
  // the solve time).
  const Eigen::Affine3d to_world = to_local.inverse ();
  const Eigen::Affine3f to_local_f = to_local.cast<float> ();
  const DenseInstance& ref = g.instances[g.reference_instance];
  std::vector<Eigen::Index> cols;
  for (Eigen::Index c = 0; c < ref.samples.cols () && c < inst.samples.cols (); ++c)
    if (ref.samples.col (c).allFinite () && inst.samples.col (c).allFinite ())
      cols.push_back (c);
  auto boundary = [&g, &features, &dense] (const DenseInstance& x) {
    return dense.model_boundary ? modelBoundary (g, features.graph, x) : x.samples;
  };
  const Eigen::Matrix3Xd ref_samples = boundary (ref), inst_samples = boundary (inst);
  Eigen::Matrix3Xd from (3, static_cast<Eigen::Index> (cols.size ())), to (3, from.cols ());
  for (std::size_t j = 0; j < cols.size (); ++j) {
    from.col (static_cast<Eigen::Index> (j)) = to_local * ref_samples.col (cols[j]);
    to.col (static_cast<Eigen::Index> (j)) = to_local * inst_samples.col (cols[j]);
  }
  pcl::PointCloud<pcl::PointNormal>::Ptr target (new pcl::PointCloud<pcl::PointNormal>);
  pcl::transformPointCloudWithNormals (*subset (cloud, inst.dense_indices), *target, to_local_f);
  if (dense.align_regions && regionBoundary (*source, target, from, to) && reposed)
    *reposed = true;
  TpsWarper<pcl::PointNormal> warper (1);
  warper.setInputCloud (source);
  warper.setInputTarget (target);
  warper.setGridResolution (dense.grid_resolution);
  warper.setRegularizationWeight (dense.regularization);
  warper.setBoundaryWeight (dense.boundary_weight);
  warper.setDataWeight (dense.data_weight);
  warper.setMaxCorrespondenceDistance (dense.truncation_radii * features.neighbour_radius);
  pcl::PointCloud<pcl::PointNormal> warped;
  if (dense.slide_iterations > 0) {
    std::vector<std::vector<Eigen::Vector3d>> lines;
    const auto& edges = inst.graph_edges;
    for (const int e : edges) {
      if (e < 0 || e >= static_cast<int> (features.graph.edges.size ()))
        continue;
      lines.emplace_back ();
      for (const auto& x : features.graph.edges[e].polyline)
        lines.back ().push_back (to_local * x.cast<double> ());
    }
    const SlidingTargets sliding (lines, to, 0.01 * features.neighbour_radius);
    warper.setMaximumIterations (1);
    for (int round = 0; round < dense.slide_iterations; ++round) {
      warper.setCorrespondences (from, to);
      warper.process (warped);
      if (warped.size () != source->size ())
        break;
      Eigen::Matrix3Xd moved (3, from.cols ());
      for (Eigen::Index c = 0; c < from.cols (); ++c)
        moved.col (c) = warper.warpPoint (from.col (c));
      sliding.slide (moved, to);
    }
  }
  warper.setCorrespondences (from, to);
  warper.setMaximumIterations (dense.iterations);
  warper.process (warped);
  if (warped.size () != source->size ())
    return false;
  const TpsWarpResult& wr = warper.getResult ();
  inst.warp_boundary_rms = wr.boundary_rms;
  inst.warp_data_rms = wr.data_rms;
  inst.warp_inlier_fraction = wr.data_inlier_fraction;
  inst.warp_iterations = wr.iterations;
  warped_shape = to_world * positions (warped);

  pcl::PointCloud<pcl::PointNormal>::Ptr landed (new pcl::PointCloud<pcl::PointNormal> (std::move (warped)));
  pcl_subsym::KdTree<pcl::PointNormal> tree;
  tree.setInputCloud (landed);
  inst.dense_uvw.assign (inst.dense_indices.size (),
                         Eigen::Vector3f::Constant (std::numeric_limits<float>::quiet_NaN ()));
  // Every instance point's reference point, between the reference's samples (snapping to
  // the nearest warped sample would add half a sample spacing of error): one Newton step
  // of inverting the warp from the nearest warped sample r, r + J(r)⁻¹ (x − f(r)), the
  // step kept in the reference surface's tangent plane at r (an offset off the warped
  // surface, noise, does not move the point off the reference surface).
  pcl::Indices nn (1);
  std::vector<float> d2 (1);
  for (std::size_t j = 0; j < inst.dense_indices.size (); ++j) {
    const auto& q = (*target)[j]; // the instance's point j, in the local frame
    if (tree.nearestKSearch (q, 1, nn, d2) != 1)
      continue;
    inst.dense_reference[j] = ref.dense_indices[nn[0]];
    const auto& r = (*source)[nn[0]];
    const Eigen::Vector3d r0 = r.getVector3fMap ().cast<double> ();
    const Eigen::Matrix3d J = warper.warpJacobian (r0);
    // A folded (det ≤ 0) or nearly singular warp, or a step much longer than the
    // residual it corrects (a stretch beyond the ×3 the matching allows), keeps r.
    Eigen::Vector3d step = Eigen::Vector3d::Zero ();
    const Eigen::Vector3d residual =
        q.getVector3fMap ().cast<double> () - (*landed)[nn[0]].getVector3fMap ().cast<double> ();
    if (J.allFinite () && J.determinant () > 1e-3 * std::pow (J.norm () / std::sqrt (3.0), 3)) {
      step = J.inverse () * residual;
      const Eigen::Vector3d n = r.getNormalVector3fMap ().cast<double> ();
      if (n.allFinite () && n.squaredNorm () > 0.0)
        step -= step.dot (n) / n.squaredNorm () * n;
      if (!step.allFinite () || step.norm () > 3.0 * residual.norm ())
        step.setZero ();
    }
    inst.dense_uvw[j] = (to_world * (r0 + step)).cast<float> ();
  }
  return true;
}

/** Groups renumbered after some were dropped or thinned: ids are positions, instance
  * ids positions in their group, labels 1.. over the whole detection. */
void
renumberGroups (DenseDetection& detection)
{
  int label = 0;
  for (std::size_t gi = 0; gi < detection.groups.size (); ++gi) {
    auto& g = detection.groups[gi];
    g.id = static_cast<int> (gi);
    for (std::size_t i = 0; i < g.instances.size (); ++i) {
      g.instances[i].id = static_cast<int> (i);
      g.instances[i].label = ++label;
    }
  }
}

/** What snapping the regions to smooth pieces did. */
struct SnapOutcome
{
  int pieces = 0;
  int snapped = 0;
  int duplicates = 0;
  int unsnapped = 0;
  int groups_dropped = 0;
};

/** Snap the cut regions (one per instance, in group order) to the smooth pieces of the
  * surface they cover (see Parameters::Dense::snap_pieces). A piece goes to the first
  * instance that takes it: groups come in the matching's order (larger patterns first),
  * so a fragment of a window found by a later group, or a second match on the same
  * window, finds its pieces taken and is dropped as a duplicate. Every point ends in one
  * region at most. Groups left with fewer than two complete instances are dropped. */
SnapOutcome
snapToPieces (const pcl::PointCloud<pcl::PointNormal>& cloud, const Features& features, double spacing,
              const Parameters& params, DenseDetection& detection, std::vector<pcl::PointIndices>& cut)
{
  SnapOutcome out;
  SmoothSegmentParameters sp;
  sp.radius = params.dense.piece_radius_spacing * spacing;
  sp.max_angle_deg = params.dense.piece_angle;
  sp.barrier_curvature = static_cast<float> (params.dense.piece_barrier * features.crease_threshold);
  sp.attach_radius = features.curvature_radius;
  std::vector<float> kmax (cloud.size (), std::numeric_limits<float>::quiet_NaN ());
  if (features.curvature)
    for (std::size_t i = 0; i < cloud.size () && i < features.curvature->size (); ++i)
      kmax[i] = std::abs ((*features.curvature)[i].kmax);
  const std::vector<int> pieces = segmentSmoothPieces (cloud, kmax, sp, out.pieces);
  std::vector<int> sizes (out.pieces, 0);
  for (const int p : pieces)
    if (p >= 0)
      ++sizes[p];

  // Host pieces (the wall, a keyboard's base) and the objects standing on them.
  std::vector<char> crease (cloud.size (), 0);
  for (std::size_t i = 0; i < cloud.size (); ++i)
    crease[i] = !(kmax[i] < sp.barrier_curvature);
  std::size_t total = 0;
  for (const int z : sizes)
    total += z;
  std::vector<char> host (out.pieces, 0);
  for (int p = 0; p < out.pieces; ++p)
    host[p] = sizes[p] >= params.dense.host_fraction * static_cast<double> (total);
  extendHost (cloud, pieces, crease, host, params.dense.host_offset_spacing * spacing, params.dense.piece_angle);
  const std::vector<int> object =
      linkPiecesIntoObjects (cloud, pieces, crease, host, params.dense.link_radii * features.curvature_radius,
                             params.dense.host_radii * features.curvature_radius);
  std::vector<std::vector<int>> piece_points (out.pieces); // ascending
  for (std::size_t i = 0; i < pieces.size (); ++i)
    if (pieces[i] >= 0)
      piece_points[pieces[i]].push_back (static_cast<int> (i));
  std::vector<std::vector<int>> members (out.pieces);
  std::vector<std::size_t> object_size (out.pieces, 0);
  for (int p = 0; p < out.pieces; ++p)
    if (object[p] >= 0) {
      members[object[p]].push_back (p);
      object_size[object[p]] += sizes[p];
    }

  // The objects a matched pattern's crease lines border: what has points within the
  // link radius of them, on the non-host pieces.
  auto object_points = std::make_shared<pcl::Indices> ();
  for (std::size_t i = 0; i < cloud.size (); ++i)
    if (pieces[i] >= 0 && object[pieces[i]] >= 0 && !crease[i])
      object_points->push_back (static_cast<int> (i));
  pcl_subsym::KdTree<pcl::PointNormal> object_tree (false);
  if (!object_points->empty ())
    object_tree.setInputCloud (cloud.makeShared (), object_points);
  std::vector<const std::vector<int>*> crease_of;
  for (const auto& g : detection.groups)
    for (const auto& inst : g.instances)
      crease_of.push_back (&inst.crease_indices);
  const double link_radius = params.dense.link_radii * features.curvature_radius;
  auto borderedObjects = [&] (const std::vector<int>& creases) {
    std::map<int, int> count;
    if (object_points->empty ())
      return std::vector<int> ();
    pcl::Indices found;
    std::vector<float> d2;
    for (const int c : creases) {
      object_tree.radiusSearch (cloud[c], link_radius, found, d2);
      std::vector<int> seen;
      for (const int j : found)
        seen.push_back (object[pieces[j]]);
      std::sort (seen.begin (), seen.end ());
      seen.erase (std::unique (seen.begin (), seen.end ()), seen.end ());
      for (const int o : seen)
        ++count[o];
    }
    std::vector<int> objects;
    for (const auto& [o, c] : count)
      if (c >= params.dense.border_fraction * static_cast<double> (creases.size ()))
        objects.push_back (o);
    return objects;
  };

  // The largest region of any group: an object may be at most object_growth times as
  // large. Fragments of one pattern (a bar, a corner) have small prisms, but the whole
  // matches show how large the repeated objects are; a longer object is several objects
  // linked across a gap (a row of windows and the plaque between them). Any group's, not
  // the region's own group's: a later group of fragments (one bar of the windows an
  // earlier group matched whole, a corner of a key) then takes its whole window or key,
  // and is dropped as a duplicate where that object is taken already, instead of
  // labelling a sliver of it as an instance of its own.
  std::size_t largest = 0;
  for (const auto& c : cut)
    largest = std::max (largest, c.indices.size ());
  std::vector<int> piece_owner (out.pieces, -1);
  std::vector<char> point_taken (cloud.size (), 0);
  std::vector<char> keep (cut.size (), 1), took (cut.size (), 0);
  for (std::size_t k = 0; k < cut.size (); ++k) {
    const std::vector<int> region (cut[k].indices.begin (), cut[k].indices.end ());
    const double limit = params.dense.object_growth * static_cast<double> (largest);
    // A taken piece brings its whole object, a bordered object comes whole, within the
    // limit; past it a taken piece comes alone.
    std::vector<char> accept (out.pieces, 0);
    bool any_taken = false;
    auto takeObject = [&] (int o) {
      if (o < 0 || static_cast<double> (object_size[o]) > limit)
        return false;
      for (const int q : members[o])
        accept[q] = 1;
      return true;
    };
    for (const int p : piecesTakenBy (region, pieces, sizes, params.dense.piece_fraction))
      if (!host[p]) {
        accept[p] = 1;
        takeObject (object[p]);
        any_taken = true;
      }
    for (const int o : borderedObjects (*crease_of[k]))
      any_taken = takeObject (o) || any_taken;
    if (!any_taken)
      continue; // keeps its prism, less what earlier regions own
    took[k] = 1;
    std::vector<char> mine (out.pieces, 0);
    bool any = false;
    for (int p = 0; p < out.pieces; ++p)
      if (accept[p] && piece_owner[p] < 0) {
        piece_owner[p] = static_cast<int> (k);
        mine[p] = 1;
        any = true;
      }
    if (!any) {
      keep[k] = 0;
      ++out.duplicates;
      continue;
    }
    // The pieces taken, and the crease points of the prism whose piece nobody else
    // took: the crease bands between the pieces (a window's reveal, a key's sides) are
    // a fit radius wide on each side of a crease and belong to the object they bound.
    auto& snapped = cut[k].indices;
    snapped.clear ();
    for (int p = 0; p < out.pieces; ++p)
      if (mine[p])
        snapped.insert (snapped.end (), piece_points[p].begin (), piece_points[p].end ());
    for (const int i : region) {
      const int p = pieces[i];
      if (crease[i] && (p < 0 || piece_owner[p] < 0))
        snapped.push_back (i);
    }
    std::sort (snapped.begin (), snapped.end ());
    ++out.snapped;
  }
  // In a group more than three quarters of whose instances took an object, one that took
  // none lies on the host alone: not a copy of the others. (At a simple majority the NUIST
  // area 6 scan lost 9 of its 41 window parts found: its groups of fragments have many
  // prisms over windows whose glass returned nothing; at three quarters it keeps 40 and
  // predicts 110 instead of 121.)
  if (params.dense.drop_unsnapped) {
    std::size_t first = 0;
    for (const auto& g : detection.groups) {
      const std::size_t n = g.instances.size ();
      std::size_t snapped = 0;
      for (std::size_t j = first; j < first + n; ++j)
        snapped += took[j];
      if (4 * snapped > 3 * n)
        for (std::size_t j = first; j < first + n; ++j)
          if (!took[j] && keep[j]) {
            keep[j] = 0;
            ++out.unsnapped;
          }
      first += n;
    }
  }
  // Snapped regions own their pieces; a prism kept as it was loses the points of pieces
  // that other regions took.
  for (std::size_t k = 0; k < cut.size (); ++k) {
    if (!keep[k])
      continue;
    auto& idx = cut[k].indices;
    idx.erase (std::remove_if (idx.begin (), idx.end (),
                               [&] (int i) {
                                 const bool other = pieces[i] >= 0 && piece_owner[pieces[i]] >= 0 &&
                                                    piece_owner[pieces[i]] != static_cast<int> (k);
                                 const bool dup = point_taken[i];
                                 point_taken[i] = 1;
                                 return other || dup;
                               }),
               idx.end ());
  }

  // Drop the duplicates and the groups they leave without two complete instances.
  std::vector<DenseGroup> groups;
  std::vector<pcl::PointIndices> kept_cut;
  std::size_t k = 0;
  for (auto& g : detection.groups) {
    std::vector<DenseInstance> instances;
    std::vector<pcl::PointIndices> group_cut;
    int complete = 0;
    for (auto& inst : g.instances) {
      if (keep[k] && !cut[k].indices.empty ()) {
        complete += inst.complete && inst.samples.allFinite ();
        instances.push_back (std::move (inst));
        group_cut.push_back (std::move (cut[k]));
      }
      ++k;
    }
    if (complete < 2) {
      ++out.groups_dropped;
      continue;
    }
    g.instances = std::move (instances);
    g.reference_instance = 0;
    groups.push_back (std::move (g));
    for (auto& c : group_cut)
      kept_cut.push_back (std::move (c));
  }
  detection.groups = std::move (groups);
  cut = std::move (kept_cut);
  renumberGroups (detection);
  return out;
}

} // namespace

DenseDetection
Pipeline::computeDense (const LoadedCloud& input, const Features& features, const DiscreteDetection& discrete)
{
  return (computeCorrespondences (input, features, computeRegions (input, features, discrete)));
}

DenseDetection
Pipeline::computeRegions (const LoadedCloud& input, const Features& features, const DiscreteDetection& discrete)
{
  // Each group and instance starts as a copy of its discrete one, which stays as
  // detectSymmetries made it.
  DenseDetection detection;
  for (const auto& g : discrete.groups)
    detection.groups.emplace_back (g);
  pcl::console::TicToc clock;
  const auto& cloud = input.cloud;
  const unsigned threads = static_cast<unsigned> (params_.general.threads);

  // ------------------------------------------------------------ stage 8a: regions
  clock.tic ();
  detection.region_margin = params_.dense.margin_radii * features.neighbour_radius;
  std::vector<Eigen::Matrix3Xd> outlines;
  std::vector<DenseInstance*> owners;
  std::vector<InstanceRegionFrame> frames;
  std::vector<pcl::PointIndices> cut;
  auto cutRegions = [&] () {
    outlines.clear ();
    owners.clear ();
    for (auto& g : detection.groups)
      for (auto& inst : g.instances) {
        outlines.push_back (instanceOutline (g, inst));
        owners.push_back (&inst);
      }
    cut.clear ();
    frames.clear ();
    if (outlines.empty ())
      return;
    InstanceRegionExtraction<pcl::PointNormal> regions;
    regions.setInputCloud (cloud);
    regions.setInputNormals (cloud);
    regions.setOutlines (outlines);
    regions.setMargin (detection.region_margin);
    regions.setDepthExtensionFraction (params_.dense.depth_extension);
    regions.setNumberOfThreads (threads);
    regions.extract (cut);
    if (cut.size () != outlines.size ())
      throw StageError ("cutting out the instances' dense regions failed");
    frames = regions.getFrames ();
  };
  cutRegions ();

  // Nested groups. The matching removes a group's edges before it searches the next, but
  // not the other creases of the same objects: what is left of a repeated object after
  // its first group (a block's top edges once its foot is matched) is repeated too, and
  // becomes a group of pieces inside the first group's instances. Each point belongs to
  // one instance: a group at least half of whose instances lie inside instances of
  // groups found before it is a part of those patterns, and is dropped whole (its other
  // instances are taken to be the same part of objects the earlier group missed; a
  // genuine pattern half of whose copies sit inside larger repeated objects, windows
  // inside balconies, is lost with it).
  int nested = 0;
  if (params_.dense.drop_nested && detection.groups.size () > 1) {
    std::vector<char> drop (detection.groups.size (), 0);
    std::vector<int> first (detection.groups.size (), 0); // index of a group's first outline
    for (std::size_t gi = 1; gi < detection.groups.size (); ++gi)
      first[gi] = first[gi - 1] + static_cast<int> (detection.groups[gi - 1].instances.size ());
    for (std::size_t gi = 1; gi < detection.groups.size (); ++gi) {
      const auto& g = detection.groups[gi];
      std::size_t inside = 0;
      for (std::size_t i = 0; i < g.instances.size (); ++i) {
        // Inside when three quarters of its outline lie inside earlier instances (one or
        // several: what is left between two neighbouring keys once the keys are matched
        // straddles both).
        const Eigen::Matrix3Xd& outline = outlines[first[gi] + i];
        int finite = 0, in = 0;
        for (Eigen::Index c = 0; c < outline.cols (); ++c) {
          if (!outline.col (c).allFinite ())
            continue;
          ++finite;
          bool covered = false;
          for (std::size_t hi = 0; hi < gi && !covered; ++hi) {
            if (drop[hi])
              continue;
            for (std::size_t j = 0; j < detection.groups[hi].instances.size () && !covered; ++j)
              covered = frames[first[hi] + j].contains (outline.col (c), detection.region_margin);
          }
          in += covered;
        }
        if (finite > 0 && 4 * in >= 3 * finite)
          ++inside;
      }
      if (2 * inside >= g.instances.size ())
        drop[gi] = 1;
    }
    nested = static_cast<int> (std::count (drop.begin (), drop.end (), 1));
    if (nested) {
      std::vector<DenseGroup> kept;
      for (std::size_t gi = 0; gi < detection.groups.size (); ++gi)
        if (!drop[gi])
          kept.push_back (std::move (detection.groups[gi]));
      detection.groups = std::move (kept);
      renumberGroups (detection);
      detection.groups_nested = nested;
      cutRegions ();
    }
  }
  SnapOutcome snap;
  if (params_.dense.snap_pieces && !cut.empty ()) {
    snap = snapToPieces (*cloud, features, input.scale.spacing, params_, detection, cut);
    owners.clear ();
    for (auto& g : detection.groups)
      for (auto& inst : g.instances)
        owners.push_back (&inst);
  }
  std::size_t in_regions = 0;
  for (std::size_t k = 0; k < cut.size (); ++k) {
    owners[k]->dense_indices.assign (cut[k].indices.begin (), cut[k].indices.end ());
    owners[k]->dense_reference.assign (cut[k].indices.size (), -1);
    owners[k]->dense_uvw.assign (cut[k].indices.size (),
                                 Eigen::Vector3f::Constant (std::numeric_limits<float>::quiet_NaN ()));
    in_regions += cut[k].indices.size ();
  }
  timings_.emplace_back ("regions", clock.toc () / 1000.0);
  {
    std::ostringstream msg;
    msg << in_regions << " points in " << outlines.size () << " instance regions (margin " << detection.region_margin
        << ")" << (nested ? ", " + std::to_string (nested) + " nested groups dropped" : "");
    if (params_.dense.snap_pieces)
      msg << ", " << snap.snapped << " snapped to " << snap.pieces << " smooth pieces (" << snap.duplicates
          << " duplicates, " << snap.unsnapped << " on the host alone, " << snap.groups_dropped << " groups dropped)";
    msg << ", " << seconds (timings_.back ().second);
    report ("regions", msg.str ());
  }
  return (detection);
}

DenseDetection
Pipeline::computeCorrespondences (const LoadedCloud& input, const Features& features, const DenseDetection& regions)
{
  // A copy of the regions' detection, with the correspondences and dense models added.
  DenseDetection detection = regions;
  pcl::console::TicToc clock;
  const auto& cloud = input.cloud;

  // ------------------------------------------------------------ stage 8b: warps
  clock.tic ();
  std::vector<std::vector<Eigen::Matrix3Xd>> warped_shapes (detection.groups.size ());
  std::vector<pcl::PointCloud<pcl::PointNormal>::ConstPtr> sources (detection.groups.size ());
  std::vector<Eigen::Affine3d, Eigen::aligned_allocator<Eigen::Affine3d>> frames (detection.groups.size (),
                                                                                  Eigen::Affine3d::Identity ());
  std::vector<std::pair<int, int>> tasks; // (group, instance)
  for (auto& g : detection.groups) {
    warped_shapes[g.id].assign (g.instances.size (), Eigen::Matrix3Xd ());
    // The dense reference: the complete instance nearest to the discrete model's mean
    // (smallest Mahalanobis distance), so that the warps onto the others deform as little
    // as possible and their errors do not pile up on one side of the shape space; but
    // not one whose region has less than half the points of the group's median region
    // (the snapping left it a part of its object, and a warp from a part does not reach
    // the rest of the others), unless every complete one is such.
    std::vector<std::size_t> sizes;
    for (const auto& inst : g.instances)
      if (!inst.dense_indices.empty ())
        sizes.push_back (inst.dense_indices.size ());
    const std::size_t median = sizes.empty () ? 0 : upperMedian (sizes);
    for (const bool whole_only : {true, false}) {
      double nearest = std::numeric_limits<double>::infinity ();
      for (const auto& inst : g.instances)
        if (inst.complete && !inst.dense_indices.empty () && inst.samples.allFinite () &&
            (!whole_only || !params_.dense.align_regions || 2 * inst.dense_indices.size () >= median) &&
            inst.mahalanobis < nearest) {
          nearest = inst.mahalanobis;
          g.reference_instance = inst.id;
        }
      if (nearest < std::numeric_limits<double>::infinity ())
        break;
    }
    DenseInstance& ref = g.instances[g.reference_instance];
    ref.dense_reference = ref.dense_indices;
    ref.dense_uvw.clear ();
    for (const int i : ref.dense_indices)
      ref.dense_uvw.push_back ((*cloud)[i].getVector3fMap ());
    if (ref.dense_indices.empty ())
      continue;
    auto source = subset (*cloud, ref.dense_indices);
    warped_shapes[g.id][g.reference_instance] = positions (*source);
    // In its principal frame, once for all the warps from it.
    frames[g.id] = principalFrame (*source);
    pcl::PointCloud<pcl::PointNormal>::Ptr local (new pcl::PointCloud<pcl::PointNormal>);
    pcl::transformPointCloudWithNormals (*source, *local, frames[g.id].cast<float> ());
    sources[g.id] = local;
    for (const auto& inst : g.instances)
      if (inst.id != g.reference_instance && !inst.dense_indices.empty ())
        tasks.emplace_back (g.id, inst.id);
  }
  // One warp per task, the tasks in parallel, each warp single-threaded (TpsWarper keeps
  // Eigen's own OpenMP sparse products out of its solves: on systems of a few thousand
  // unknowns their fork-join costs more than the product).
  std::vector<char> ok (tasks.size (), 0), reposed (tasks.size (), 0);
  {
#ifdef _OPENMP
    const int nthreads = params_.general.threads > 0 ? params_.general.threads : omp_get_max_threads ();
#else
    const int nthreads = 1;
#endif
    const int count = static_cast<int> (tasks.size ());
    auto& groups = detection.groups;
    const Parameters::Dense& dense = params_.dense;
#pragma omp parallel for default(none) shared(tasks, ok, reposed, groups, sources, frames, warped_shapes, cloud,       \
                                              features, dense, count) schedule(dynamic, 1) num_threads(nthreads)
    for (int t = 0; t < count; ++t) {
      DenseGroup& g = groups[tasks[t].first];
      DenseInstance& inst = g.instances[tasks[t].second];
      bool moved = false;
      ok[t] = warpReferenceOnto (*cloud, features, dense, g, sources[g.id], frames[g.id], inst,
                                 warped_shapes[g.id][inst.id], &moved);
      reposed[t] = moved;
    }
  }
  int failed = 0;
  double worst_boundary = 0.0;
  for (std::size_t t = 0; t < tasks.size (); ++t) {
    failed += !ok[t];
    if (ok[t])
      worst_boundary =
          std::max (worst_boundary, detection.groups[tasks[t].first].instances[tasks[t].second].warp_boundary_rms);
  }
  const std::size_t warps = tasks.size ();
  timings_.emplace_back ("dense_correspondence", clock.toc () / 1000.0);
  {
    std::ostringstream msg;
    const auto moved = std::count (reposed.begin (), reposed.end (), 1);
    msg << warps << " warps of reference regions" << (failed ? " (" + std::to_string (failed) + " failed)" : "")
        << (moved ? ", " + std::to_string (moved) + " posed by their regions" : "") << ", worst boundary RMS "
        << worst_boundary << ", " << seconds (timings_.back ().second);
    report ("dense_correspondence", msg.str ());
  }

  // ------------------------------------------------------------ stage 9: dense model
  clock.tic ();
  int models = 0;
  std::ostringstream dims;
  for (auto& g : detection.groups) {
    const auto& shapes = warped_shapes[g.id];
    SubspaceModel::ShapeList complete;
    for (const auto& inst : g.instances)
      if (inst.complete && shapes[inst.id].cols () > 0)
        complete.push_back (shapes[inst.id]);
    if (complete.size () < 2)
      continue;
    detail::ModelSigma sigma;
    const auto model = detail::buildGroupModel (complete, params_.subspace, "dense subspace model", sigma);
    g.dense_sigma = sigma.value;
    const Eigen::VectorXd& all = model->getAllEigenvalues ();
    g.dense_model = model;
    g.dense_dimension = model->getDimension ();
    g.dense_eigenvalues = model->getEigenvalues ();
    g.dense_all_eigenvalues = all;
    for (auto& inst : g.instances) {
      if (shapes[inst.id].cols () == 0)
        continue;
      const SubspaceModel::Projection p = model->project (shapes[inst.id]);
      inst.dense_fit = true;
      inst.dense_transform = p.transformation;
      inst.dense_coefficients = p.coefficients;
      inst.dense_mahalanobis = p.mahalanobis;
    }
    dims << (models ? ", " : " (dimensions ") << g.dense_dimension;
    ++models;
  }
  timings_.emplace_back ("dense_model", clock.toc () / 1000.0);
  {
    std::ostringstream msg;
    msg << models << " dense models" << (models ? dims.str () + ")" : "") << ", " << seconds (timings_.back ().second);
    report ("dense_model", msg.str ());
  }
  return (detection);
}

Labels
Pipeline::labelPoints (const LoadedCloud& input, const DenseDetection& detection)
{
  pcl::console::TicToc clock;
  clock.tic ();
  const float nan = std::numeric_limits<float>::quiet_NaN ();
  const auto& cloud = *input.cloud;
  const Eigen::Vector3d& offset = input.offset;
  auto toFile = [&offset] (const pcl::PointNormal& p) {
    return (p.getVector3fMap ().cast<double> () + offset).cast<float> ();
  };

  // Per analysis point: its instance (index into `owners`) and u v w.
  struct Owner
  {
    int group;
    const DenseInstance* instance;
  };
  std::vector<Owner> owners;
  std::vector<int> owner_of (cloud.size (), -1);
  std::vector<Eigen::Vector3f> uvw (cloud.size (), Eigen::Vector3f::Constant (nan));
  for (const auto& g : detection.groups)
    for (const auto& inst : g.instances) {
      const int o = static_cast<int> (owners.size ());
      owners.push_back ({g.id, &inst});
      for (std::size_t j = 0; j < inst.dense_indices.size (); ++j) {
        owner_of[inst.dense_indices[j]] = o;
        if (j < inst.dense_uvw.size () && inst.dense_uvw[j].allFinite ())
          uvw[inst.dense_indices[j]] = (inst.dense_uvw[j].cast<double> () + offset).cast<float> ();
      }
    }

  // One row per file point. Rows come from the analysis points through input_index, or,
  // for a resampled cloud, through row_to_analysis (positions from the cloud it was
  // resampled from).
  Labels labels;
  labels.resize (input.num_input_points);
  for (auto& p : labels) {
    p.x = p.y = p.z = nan;
    p.label = 0;
    p.group = -1;
    p.u = p.v = p.w = nan;
  }
  labels.width = static_cast<std::uint32_t> (labels.size ());
  labels.height = 1;
  labels.is_dense = input.num_dropped == 0;
  const LoadedCloud& rows = input.resampled_from ? *input.resampled_from : input;
  for (std::size_t i = 0; i < rows.cloud->size (); ++i) {
    auto& p = labels[rows.input_index[i]];
    p.getVector3fMap () = toFile ((*rows.cloud)[i]);
  }
  std::vector<int> analysis_of_row = input.row_to_analysis;
  if (analysis_of_row.empty ()) {
    analysis_of_row.assign (input.num_input_points, -1);
    for (std::size_t i = 0; i < cloud.size (); ++i)
      analysis_of_row[input.input_index[i]] = static_cast<int> (i);
  }
  if (analysis_of_row.size () != labels.size ())
    throw PreconditionError ("Pipeline::labelPoints: the row map does not cover the file's rows");
  std::size_t labelled = 0;
  for (std::size_t row = 0; row < labels.size (); ++row) {
    const int a = analysis_of_row[row];
    if (a < 0 || owner_of[a] < 0)
      continue;
    const Owner& o = owners[owner_of[a]];
    auto& p = labels[row];
    p.label = static_cast<std::uint32_t> (o.instance->label);
    p.group = o.group;
    p.u = uvw[a].x ();
    p.v = uvw[a].y ();
    p.w = uvw[a].z ();
    ++labelled;
  }
  timings_.emplace_back ("labels", clock.toc () / 1000.0);
  std::ostringstream msg;
  msg << labelled << " of " << labels.size () << " rows labelled"
      << (input.resampled_from ? " (through the resampling)" : "") << ", " << seconds (timings_.back ().second);
  report ("labels", msg.str ());
  return (labels);
}

std::map<std::uint32_t, std::size_t>
countLabelledRows (const Labels& labels)
{
  std::map<std::uint32_t, std::size_t> rows;
  for (const auto& p : labels)
    if (p.label != 0)
      ++rows[p.label];
  return (rows);
}

} // namespace pcl_subsym
