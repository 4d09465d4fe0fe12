/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Explicit instantiations of ShapeCompletion for the common point types. Other
 * types: include <pcl_subsym/apps/impl/shape_completion.hpp>.
 */
#include <pcl_subsym/apps/shape_completion.h>
#include <pcl_subsym/apps/impl/shape_completion.hpp>

#ifndef PCL_NO_PRECOMPILE
#include <boost/preprocessor/seq/for_each.hpp>

#define PCL_SUBSYM_COMPLETE_POINT_TYPES                                                                                \
  (pcl::PointXYZ) (pcl::PointXYZI) (pcl::PointXYZRGB) (pcl::PointXYZRGBA) (pcl::PointNormal) (                         \
      pcl::PointXYZRGBNormal) (pcl::PointXYZINormal)

#define PCL_SUBSYM_COMPLETE_INSTANTIATE_IMPL(r, data, T) PCL_SUBSYM_INSTANTIATE_ShapeCompletion (T)

BOOST_PP_SEQ_FOR_EACH (PCL_SUBSYM_COMPLETE_INSTANTIATE_IMPL, _, PCL_SUBSYM_COMPLETE_POINT_TYPES)
#endif // PCL_NO_PRECOMPILE
