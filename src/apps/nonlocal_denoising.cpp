/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Explicit instantiations of NonLocalDenoising for the common point types. Other
 * types: include <pcl_subsym/apps/impl/nonlocal_denoising.hpp>.
 */
#include <pcl_subsym/apps/nonlocal_denoising.h>
#include <pcl_subsym/apps/impl/nonlocal_denoising.hpp>

#ifndef PCL_NO_PRECOMPILE
#include <boost/preprocessor/seq/for_each.hpp>

#define PCL_SUBSYM_DENOISE_POINT_TYPES                                                                                 \
  (pcl::PointXYZ) (pcl::PointXYZI) (pcl::PointXYZRGB) (pcl::PointXYZRGBA) (pcl::PointNormal) (                         \
      pcl::PointXYZRGBNormal) (pcl::PointXYZINormal)

#define PCL_SUBSYM_DENOISE_INSTANTIATE_IMPL(r, data, T) PCL_SUBSYM_INSTANTIATE_NonLocalDenoising (T)

BOOST_PP_SEQ_FOR_EACH (PCL_SUBSYM_DENOISE_INSTANTIATE_IMPL, _, PCL_SUBSYM_DENOISE_POINT_TYPES)
#endif // PCL_NO_PRECOMPILE
