#include <pcl_subsym/apps/instance_map.h>
#include <pcl_subsym/dense/tps_warper.h>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <cmath>

namespace pcl_subsym
{

bool
fitInstanceMap (const Eigen::Matrix3Xf& from, const Eigen::Matrix3Xf& to, const Eigen::Matrix3Xf& query,
                const InstanceMapOptions& options, Eigen::Matrix3Xf& mapped, std::vector<Eigen::Matrix3f>* jacobians)
{
  mapped.resize (3, 0);
  if (jacobians)
    jacobians->clear ();
  if (from.cols () != to.cols () || query.cols () == 0)
    return false;
  std::vector<Eigen::Index> finite;
  for (Eigen::Index j = 0; j < from.cols (); ++j)
    if (from.col (j).allFinite () && to.col (j).allFinite ())
      finite.push_back (j);
  if (finite.size () < 4)
    return false;
  const std::size_t n = std::min (finite.size (), std::max<std::size_t> (4, options.max_pairs));
  Eigen::Matrix3Xd src (3, n), dst (3, n);
  for (std::size_t k = 0; k < n; ++k) {
    const Eigen::Index j = finite[(k * finite.size ()) / n];
    src.col (k) = from.col (j).cast<double> ();
    dst.col (k) = to.col (j).cast<double> ();
  }
  // The step of the Jacobian's differences: small against a cell, far above float noise.
  const double diagonal = (src.rowwise ().maxCoeff () - src.rowwise ().minCoeff ()).norm ();
  const float step = static_cast<float> (1e-3 * std::max (diagonal, 1e-12));

  // Query points, then (for the Jacobian) the same points shifted along x, y and z.
  const Eigen::Index m = query.cols ();
  const int copies = jacobians ? 4 : 1;
  auto cloud = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
  cloud->resize (static_cast<std::size_t> (m * copies));
  for (int c = 0; c < copies; ++c)
    for (Eigen::Index j = 0; j < m; ++j) {
      Eigen::Vector3f p = query.col (j);
      if (c > 0)
        p[c - 1] += step;
      (*cloud)[static_cast<std::size_t> (c * m + j)].getVector3fMap () = p;
    }
  // The target only feeds the data term, which is off; TpsWarper still wants one.
  auto target = pcl::make_shared<pcl::PointCloud<pcl::PointNormal>> ();
  target->resize (n);
  for (std::size_t k = 0; k < n; ++k) {
    (*target)[k].getVector3fMap () = dst.col (k).cast<float> ();
    (*target)[k].normal_x = 0.f;
    (*target)[k].normal_y = 0.f;
    (*target)[k].normal_z = 1.f;
  }
  TpsWarper<pcl::PointXYZ> warper (static_cast<unsigned int> (std::max (0, options.threads)));
  warper.setInputCloud (cloud);
  warper.setInputTarget (target);
  warper.setCorrespondences (src, dst);
  warper.setDataWeight (0.0);
  warper.setMaximumIterations (1);
  warper.setGridResolution (std::max (1, options.grid_resolution));
  warper.setRegularizationWeight (options.regularization);
  pcl::PointCloud<pcl::PointXYZ> warped;
  warper.process (warped);
  if (warped.size () != cloud->size ())
    return false;
  mapped.resize (3, m);
  for (Eigen::Index j = 0; j < m; ++j)
    mapped.col (j) = warped[static_cast<std::size_t> (j)].getVector3fMap ();
  if (jacobians) {
    jacobians->resize (static_cast<std::size_t> (m));
    for (Eigen::Index j = 0; j < m; ++j)
      for (int c = 0; c < 3; ++c)
        (*jacobians)[static_cast<std::size_t> (j)].col (c) =
            (warped[static_cast<std::size_t> ((c + 1) * m + j)].getVector3fMap () - mapped.col (j)) / step;
  }
  return mapped.allFinite ();
}

} // namespace pcl_subsym
