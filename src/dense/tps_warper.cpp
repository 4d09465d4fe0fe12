/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Explicit instantiations of TpsWarper for the common point types. Other types: include
 * <pcl_subsym/dense/impl/tps_warper.hpp>.
 */
#include <pcl_subsym/dense/tps_warper.h>
#include <pcl_subsym/dense/impl/tps_warper.hpp>

#ifndef PCL_NO_PRECOMPILE
#include <boost/preprocessor/seq/for_each.hpp>

// A curated subset of PCL_XYZ_POINT_TYPES: the plain, coloured, intensity and normal
// variants a pipeline carries.
#define PCL_SUBSYM_TPS_POINT_TYPES                                                                                     \
  (pcl::PointXYZ) (pcl::PointXYZI) (pcl::PointXYZRGB) (pcl::PointXYZRGBA) (pcl::PointNormal) (                         \
      pcl::PointXYZRGBNormal) (pcl::PointXYZINormal)

#define PCL_SUBSYM_TPS_INSTANTIATE_IMPL(r, data, T) PCL_SUBSYM_INSTANTIATE_TpsWarper (T)

BOOST_PP_SEQ_FOR_EACH (PCL_SUBSYM_TPS_INSTANTIATE_IMPL, _, PCL_SUBSYM_TPS_POINT_TYPES)
#endif // PCL_NO_PRECOMPILE
