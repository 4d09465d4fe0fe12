/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Explicit instantiations of IntrinsicDescriptorEstimation for the point types the
 * pipeline and the tools use. Other combinations: include
 * <pcl_subsym/features/impl/intrinsic_descriptor.hpp>.
 */
#include <pcl_subsym/features/intrinsic_descriptor.h>
#include <pcl_subsym/features/impl/intrinsic_descriptor.hpp>

#ifndef PCL_NO_PRECOMPILE
PCL_SUBSYM_INSTANTIATE_IntrinsicDescriptorEstimation (pcl::PointXYZ, pcl::Normal, pcl_subsym::IntrinsicDescriptor)
    PCL_SUBSYM_INSTANTIATE_IntrinsicDescriptorEstimation (pcl::PointNormal, pcl::PointNormal,
                                                          pcl_subsym::IntrinsicDescriptor)
#endif // PCL_NO_PRECOMPILE
