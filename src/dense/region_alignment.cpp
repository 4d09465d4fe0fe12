/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Rigid pose of a reference region on an instance region (see region_alignment.h).
 */
#include <pcl_subsym/search/kdtree.h>
#include <pcl_subsym/dense/region_alignment.h>

#include <pcl/common/centroid.h>
#include <pcl/common/common.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/registration/icp.h>
#include <pcl/registration/transformation_estimation_point_to_plane_lls.h>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>

namespace pcl_subsym
{

namespace
{

/** Finite points with finite normals, at most max_points of them by an even stride. */
pcl::PointCloud<pcl::PointNormal>::Ptr
strided (const pcl::PointCloud<pcl::PointNormal>& cloud, int max_points)
{
  pcl::PointCloud<pcl::PointNormal>::Ptr out (new pcl::PointCloud<pcl::PointNormal>);
  for (const auto& p : cloud)
    if (p.getVector3fMap ().allFinite () && p.getNormalVector3fMap ().allFinite ())
      out->push_back (p);
  if (max_points > 0 && out->size () > static_cast<std::size_t> (max_points)) {
    pcl::PointCloud<pcl::PointNormal>::Ptr thin (new pcl::PointCloud<pcl::PointNormal>);
    const double step = static_cast<double> (out->size ()) / max_points;
    for (int i = 0; i < max_points; ++i)
      thin->push_back ((*out)[static_cast<std::size_t> (i * step)]);
    out = thin;
  }
  return out;
}

/** Sum of squared truncated distances from the moved points of `from` to `tree`'s cloud,
  * a pair whose normals disagree counted as truncated. */
double
truncatedSum (const pcl::PointCloud<pcl::PointNormal>& from, const Eigen::Matrix4d& t,
              const pcl_subsym::KdTree<pcl::PointNormal>& tree, double truncation, double min_cos)
{
  const Eigen::Matrix3d r = t.topLeftCorner<3, 3> ();
  const Eigen::Vector3d shift = t.topRightCorner<3, 1> ();
  const auto& to = *tree.getInputCloud ();
  const double t2 = truncation * truncation;
  pcl::Indices nn (1);
  std::vector<float> d2 (1);
  double sum = 0.0;
  for (const auto& p : from) {
    pcl::PointNormal q;
    q.getVector3fMap () = (r * p.getVector3fMap ().cast<double> () + shift).cast<float> ();
    if (tree.nearestKSearch (q, 1, nn, d2) != 1) {
      sum += t2;
      continue;
    }
    const Eigen::Vector3d n = r * p.getNormalVector3fMap ().cast<double> ();
    const Eigen::Vector3d m = to[nn[0]].getNormalVector3fMap ().cast<double> ();
    const bool agree = n.dot (m) >= min_cos * n.norm () * m.norm ();
    sum += agree ? std::min (static_cast<double> (d2[0]), t2) : t2;
  }
  return sum;
}

/** PCL's linearised point-to-plane step, damped and centred. PCL's own solve inverts
  * AᵀA as it is, which is singular on a flat or cylindrical region (an in-plane slide or
  * a turn about the normal changes no point-to-plane distance) and then turns the pose
  * into NaN. Here the pairs are centred on the moved source's centroid (the rotation
  * columns of A are then lever arms of the region's size, not of its distance from the
  * origin) and AᵀA gets a millionth of its mean diagonal added: directions no pair
  * constrains stay where they are. */
class DampedPointToPlane
  : public pcl::registration::TransformationEstimationPointToPlaneLLS<pcl::PointNormal, pcl::PointNormal, float>
{
public:
  using Base = pcl::registration::TransformationEstimationPointToPlaneLLS<pcl::PointNormal, pcl::PointNormal, float>;
  using Base::estimateRigidTransformation;

  void
  estimateRigidTransformation (const pcl::PointCloud<pcl::PointNormal>& source,
                               const pcl::PointCloud<pcl::PointNormal>& target, const pcl::Correspondences& pairs,
                               Matrix4& transform) const override
  {
    transform.setIdentity ();
    Eigen::Vector3d centre = Eigen::Vector3d::Zero ();
    int n = 0;
    for (const auto& c : pairs) {
      centre += source[c.index_query].getVector3fMap ().cast<double> ();
      ++n;
    }
    if (n < 6)
      return;
    centre /= n;
    Eigen::Matrix<double, 6, 6> ata = Eigen::Matrix<double, 6, 6>::Zero ();
    Eigen::Matrix<double, 6, 1> atb = Eigen::Matrix<double, 6, 1>::Zero ();
    for (const auto& c : pairs) {
      const Eigen::Vector3d s = source[c.index_query].getVector3fMap ().cast<double> () - centre;
      const Eigen::Vector3d d = target[c.index_match].getVector3fMap ().cast<double> () - centre;
      const Eigen::Vector3d m = target[c.index_match].getNormalVector3fMap ().cast<double> ();
      if (!s.allFinite () || !d.allFinite () || !m.allFinite ())
        continue;
      Eigen::Matrix<double, 6, 1> a;
      a << s.cross (m), m;
      ata += a * a.transpose ();
      atb += a * m.dot (d - s);
    }
    ata.diagonal ().array () += 1e-6 * ata.trace () / 6.0 + std::numeric_limits<double>::min ();
    const Eigen::Matrix<double, 6, 1> x = ata.ldlt ().solve (atb);
    if (!x.allFinite ())
      return;
    const Eigen::Matrix3d r =
        (Eigen::AngleAxisd (x (2), Eigen::Vector3d::UnitZ ()) * Eigen::AngleAxisd (x (1), Eigen::Vector3d::UnitY ()) *
         Eigen::AngleAxisd (x (0), Eigen::Vector3d::UnitX ()))
            .toRotationMatrix ();
    // About the centroid: p -> R (p - c) + c + t.
    transform.topLeftCorner<3, 3> () = r.cast<float> ();
    transform.topRightCorner<3, 1> () = (centre - r * centre + x.tail<3> ()).cast<float> ();
  }
};

/** Proper orthonormal principal axes (columns, largest variance first) and the centroid. */
void
principalFrame (const pcl::PointCloud<pcl::PointNormal>& cloud, Eigen::Matrix3d& axes, Eigen::Vector3d& centre)
{
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
  Eigen::Vector4d c = Eigen::Vector4d::Zero ();
  pcl::computeMeanAndCovarianceMatrix (cloud, cov, c);
  centre = c.head<3> ();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es (cov);
  axes = es.eigenvectors ().rowwise ().reverse ();
  if (axes.determinant () < 0.0)
    axes.col (2) = -axes.col (2);
}

Eigen::Matrix4d
rigid (const Eigen::Matrix3d& r, const Eigen::Vector3d& t)
{
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity ();
  m.topLeftCorner<3, 3> () = r;
  m.topRightCorner<3, 1> () = t;
  return m;
}

double
rotationAngle (const Eigen::Matrix3d& r)
{
  return std::acos (std::clamp ((r.trace () - 1.0) / 2.0, -1.0, 1.0));
}

} // namespace

////////////////////////////////////////////////////////////////////////////////////////
double
rotationBetween (const Eigen::Matrix4d& a, const Eigen::Matrix4d& b)
{
  return rotationAngle (a.topLeftCorner<3, 3> ().transpose () * b.topLeftCorner<3, 3> ());
}

////////////////////////////////////////////////////////////////////////////////////////
RegionAlignment
alignRegion (const pcl::PointCloud<pcl::PointNormal>& reference, const pcl::PointCloud<pcl::PointNormal>& instance,
             const Eigen::Matrix4d& guess, const RegionAlignmentParameters& params)
{
  RegionAlignment out;
  out.pose.transform = guess;
  out.pose.score = std::numeric_limits<double>::infinity ();
  out.pose.angle = rotationAngle (guess.topLeftCorner<3, 3> ());
  const auto ref = strided (reference, params.max_points);
  const auto inst = strided (instance, params.max_points);
  if (ref->size () < 3 || inst->size () < 3)
    return (out);

  Eigen::Matrix3d ref_axes, inst_axes;
  Eigen::Vector3d ref_centre, inst_centre;
  principalFrame (*ref, ref_axes, ref_centre);
  principalFrame (*inst, inst_axes, inst_centre);
  double truncation = params.truncation;
  if (!(truncation > 0.0)) {
    Eigen::Vector4f lo, hi;
    pcl::getMinMax3D (reference, lo, hi);
    truncation = 0.05 * (hi - lo).head<3> ().norm ();
  }
  if (!(truncation > 0.0))
    return (out);

  std::vector<Eigen::Matrix4d> starts{guess, rigid (Eigen::Matrix3d::Identity (), inst_centre - ref_centre)};
  // The four proper rotations of the reference's principal frame onto the instance's:
  // an axis pair flipped at a time (a turn by 180° about the third axis).
  const double signs[4][3] = {{1, 1, 1}, {-1, -1, 1}, {-1, 1, -1}, {1, -1, -1}};
  for (const auto& s : signs) {
    const Eigen::Matrix3d r = inst_axes * Eigen::Vector3d (s[0], s[1], s[2]).asDiagonal () * ref_axes.transpose ();
    starts.push_back (rigid (r, inst_centre - r * ref_centre));
  }

  // Full-resolution trees for the score: the strided subsets pair a point with one about
  // a stride away, not with its true nearest neighbour.
  pcl::PointCloud<pcl::PointNormal>::Ptr ref_all (new pcl::PointCloud<pcl::PointNormal>);
  pcl::PointCloud<pcl::PointNormal>::Ptr inst_all (new pcl::PointCloud<pcl::PointNormal>);
  *ref_all = *strided (reference, 0);
  *inst_all = *strided (instance, 0);
  pcl_subsym::KdTree<pcl::PointNormal> ref_tree, inst_tree;
  ref_tree.setInputCloud (ref_all);
  inst_tree.setInputCloud (inst_all);
  const double min_cos = std::cos (params.max_normal_angle_deg * M_PI / 180.0);

  // Point-to-plane: a window is mostly flat, and point-to-point pairs slide along it for
  // many iterations before the pose settles.
  pcl::IterativeClosestPoint<pcl::PointNormal, pcl::PointNormal> icp;
  icp.setTransformationEstimation (std::make_shared<DampedPointToPlane> ());
  icp.setInputSource (ref);
  icp.setInputTarget (inst_all);
  icp.setMaxCorrespondenceDistance (truncation);
  icp.setMaximumIterations (params.iterations);
  // Converged when a step moves by less than a ten-thousandth of the truncation and turns
  // by less than about 0.01°, or the mean squared distance changes by less than 1e-5 of
  // itself (lengths relative to the region: the same in metres and millimetres).
  icp.setTransformationEpsilon (1e-8 * truncation * truncation);
  icp.setTransformationRotationEpsilon (1.0 - 1e-8);
  icp.setEuclideanFitnessEpsilon (1e-5);
  const double count = static_cast<double> (ref->size () + inst->size ());
  for (const auto& start : starts) {
    pcl::PointCloud<pcl::PointNormal> moved;
    icp.align (moved, start.cast<float> ());
    RegionPose pose;
    pose.transform = icp.getFinalTransformation ().cast<double> ();
    if (!pose.transform.allFinite ())
      pose.transform = start;
    const Eigen::Matrix4d back = pose.transform.inverse ();
    pose.score = std::sqrt ((truncatedSum (*ref, pose.transform, inst_tree, truncation, min_cos) +
                             truncatedSum (*inst, back, ref_tree, truncation, min_cos)) /
                            count);
    pose.angle = rotationAngle (pose.transform.topLeftCorner<3, 3> ());
    out.starts.push_back (pose);
  }
  double best = std::numeric_limits<double>::infinity ();
  for (const auto& p : out.starts)
    best = std::min (best, p.score);
  // A floor of a thousandth of the truncation keeps exact fits (score 0) comparable.
  const double bound = params.slack * std::max (best, 1e-3 * truncation);
  int chosen = -1;
  for (int k = 0; k < static_cast<int> (out.starts.size ()); ++k) {
    const auto& p = out.starts[k];
    if (!(p.score <= bound))
      continue;
    if (chosen < 0 || p.angle < out.starts[chosen].angle - 1e-6 ||
        (std::abs (p.angle - out.starts[chosen].angle) <= 1e-6 && p.score < out.starts[chosen].score))
      chosen = k;
  }
  if (chosen >= 0) {
    out.chosen = chosen;
    out.pose = out.starts[chosen];
  }
  return (out);
}

////////////////////////////////////////////////////////////////////////////////////////
Eigen::Matrix4d
fitRegionAffine (const pcl::PointCloud<pcl::PointNormal>& reference, const pcl::PointCloud<pcl::PointNormal>& instance,
                 const Eigen::Matrix4d& start, const RegionAlignmentParameters& params)
{
  Eigen::Matrix4d map = start;
  const auto ref = strided (reference, params.max_points);
  const auto inst = strided (instance, params.max_points);
  if (ref->size () < 4 || inst->size () < 4 || !(params.truncation > 0.0))
    return map;
  pcl_subsym::KdTree<pcl::PointNormal> ref_tree, inst_tree;
  ref_tree.setInputCloud (strided (reference, 0));
  inst_tree.setInputCloud (strided (instance, 0));
  const auto& ref_all = *ref_tree.getInputCloud ();
  const auto& inst_all = *inst_tree.getInputCloud ();
  const double t2 = params.truncation * params.truncation;
  const double min_cos = std::cos (params.max_normal_angle_deg * M_PI / 180.0);
  {
    // First the stretch the second moments give: along each principal axis of the
    // reference, the ratio of the instance's spread (turned back by the start's
    // rotation) to the reference's; the centroids matched. Point pairs alone pull a
    // stretch in slowly, a spacing or so per iteration.
    Eigen::Matrix3d axes, inst_axes;
    Eigen::Vector3d centre, inst_centre;
    principalFrame (ref_all, axes, centre);
    principalFrame (inst_all, inst_axes, inst_centre);
    const Eigen::Matrix3d r = start.topLeftCorner<3, 3> ();
    Eigen::Matrix3d cov_ref = Eigen::Matrix3d::Zero (), cov_inst = Eigen::Matrix3d::Zero ();
    for (const auto& p : ref_all) {
      const Eigen::Vector3d d = p.getVector3fMap ().cast<double> () - centre;
      cov_ref += d * d.transpose ();
    }
    for (const auto& p : inst_all) {
      const Eigen::Vector3d d = r.transpose () * (p.getVector3fMap ().cast<double> () - inst_centre);
      cov_inst += d * d.transpose ();
    }
    cov_ref /= static_cast<double> (ref_all.size ());
    cov_inst /= static_cast<double> (inst_all.size ());
    Eigen::Vector3d scale = Eigen::Vector3d::Ones ();
    for (int k = 0; k < 3; ++k) {
      const double u = axes.col (k).dot (cov_ref * axes.col (k)), v = axes.col (k).dot (cov_inst * axes.col (k));
      if (u > 0.0 && v > 0.0 && std::isfinite (u) && std::isfinite (v))
        scale (k) = std::sqrt (v / u);
    }
    const Eigen::Matrix3d a = r * axes * scale.asDiagonal () * axes.transpose ();
    if (a.allFinite () && a.determinant () > 0.0) {
      map.topLeftCorner<3, 3> () = a;
      map.topRightCorner<3, 1> () = inst_centre - a * centre;
    }
  }
  pcl::Indices nn (1);
  std::vector<float> d2 (1);
  for (int it = 0; it < params.iterations; ++it) {
    const Eigen::Matrix3d a = map.topLeftCorner<3, 3> ();
    const Eigen::Vector3d b = map.topRightCorner<3, 1> ();
    // The normals move by the inverse transpose.
    const Eigen::Matrix3d an = a.inverse ().transpose ();
    const Eigen::Matrix4d back = map.inverse ();
    const Eigen::Matrix3d ai = back.topLeftCorner<3, 3> ();
    const Eigen::Vector3d bi = back.topRightCorner<3, 1> ();
    std::vector<Eigen::Vector3d> xs, ys; // reference point, instance point
    // Each point of `from`, moved by (r, t), paired with its nearest point of `tree`'s
    // cloud when within the truncation and with the normals (compared in the instance's
    // frame) agreeing; `forward` says which side is the reference.
    auto pair = [&] (const pcl::PointCloud<pcl::PointNormal>& from, const Eigen::Matrix3d& r, const Eigen::Vector3d& t,
                     const pcl_subsym::KdTree<pcl::PointNormal>& tree, bool forward) {
      const auto& to = *tree.getInputCloud ();
      for (const auto& p : from) {
        const Eigen::Vector3d x = p.getVector3fMap ().cast<double> ();
        pcl::PointNormal q;
        q.getVector3fMap () = (r * x + t).cast<float> ();
        if (tree.nearestKSearch (q, 1, nn, d2) != 1 || d2[0] > t2)
          continue;
        const Eigen::Vector3d y = to[nn[0]].getVector3fMap ().cast<double> ();
        const Eigen::Vector3d n = an * (forward ? p : to[nn[0]]).getNormalVector3fMap ().cast<double> ();
        const Eigen::Vector3d m = (forward ? to[nn[0]] : p).getNormalVector3fMap ().cast<double> ();
        if (n.dot (m) < min_cos * n.norm () * m.norm ())
          continue;
        xs.push_back (forward ? x : y);
        ys.push_back (forward ? y : x);
      }
    };
    pair (*ref, a, b, inst_tree, true);
    pair (*inst, ai, bi, ref_tree, false);
    const int pairs = static_cast<int> (xs.size ());
    if (pairs < 12)
      break;
    // Least squares of y − ȳ = A (x − x̄) in centred coordinates (conditioned by the
    // region's size, not its distance from the origin); a set too flat to fix all nine
    // entries of A (a singular value below 1e-6 of the largest) ends the iterations.
    Eigen::Vector3d cx = Eigen::Vector3d::Zero (), cy = Eigen::Vector3d::Zero ();
    for (int k = 0; k < pairs; ++k) {
      cx += xs[k];
      cy += ys[k];
    }
    cx /= pairs;
    cy /= pairs;
    Eigen::MatrixXd X (pairs, 3), Y (pairs, 3);
    for (int k = 0; k < pairs; ++k) {
      X.row (k) = (xs[k] - cx).transpose ();
      Y.row (k) = (ys[k] - cy).transpose ();
    }
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd (X, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const Eigen::Vector3d sv = svd.singularValues ();
    if (!(sv (2) > 1e-6 * sv (0)))
      break;
    const Eigen::Matrix3d at = svd.solve (Y); // Aᵀ
    Eigen::Matrix4d next = Eigen::Matrix4d::Identity ();
    next.topLeftCorner<3, 3> () = at.transpose ();
    next.topRightCorner<3, 1> () = cy - at.transpose () * cx;
    if (!next.allFinite () || !(next.topLeftCorner<3, 3> ().determinant () > 0.0))
      break;
    const double change =
        (next - map).topLeftCorner<3, 3> ().norm () + (next - map).topRightCorner<3, 1> ().norm () / params.truncation;
    map = next;
    if (change < 1e-9)
      break;
  }
  return map;
}

} // namespace pcl_subsym
