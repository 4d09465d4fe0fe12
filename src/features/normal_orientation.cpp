/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Explicit instantiations of the normal orientation helpers for the point types with
 * normals that the tools and most pipelines use. Other types: include
 * <pcl_subsym/features/impl/normal_orientation.hpp>.
 */
#include <pcl_subsym/features/normal_orientation.h>
#include <pcl_subsym/features/impl/normal_orientation.hpp>

#include <pcl/point_types.h>

#ifndef PCL_NO_PRECOMPILE
PCL_SUBSYM_INSTANTIATE_NormalOrientation (pcl::PointNormal)
    PCL_SUBSYM_INSTANTIATE_NormalOrientation (pcl::PointXYZRGBNormal)
        PCL_SUBSYM_INSTANTIATE_NormalOrientation (pcl::PointXYZINormal)
#endif // PCL_NO_PRECOMPILE
