/*
 * Test helper shared by the crease and graph tests: signed curvature of a test shape.
 */
#pragma once

#include <analytic_shapes.h>
#include <pcl_subsym/features/signed_curvature.h>

namespace pcl_subsym
{
namespace test
{

/** \brief SignedCurvatureEstimation with a radius search over the shape itself. */
inline pcl::PointCloud<pcl_subsym::SignedCurvature>::Ptr
curvatureOf (const ShapeCloud::ConstPtr& cloud, double radius, unsigned int threads = 0)
{
  pcl_subsym::SignedCurvatureEstimation<pcl::PointNormal, pcl::PointNormal> est (threads);
  est.setInputCloud (cloud);
  est.setInputNormals (cloud);
  est.setRadiusSearch (radius);
  pcl::PointCloud<pcl_subsym::SignedCurvature>::Ptr out (new pcl::PointCloud<pcl_subsym::SignedCurvature>);
  est.compute (*out);
  return (out);
}

} // namespace test
} // namespace pcl_subsym
