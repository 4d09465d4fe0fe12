/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Explicit instantiations of SignedCurvatureEstimation for the common point types: the
 * XYZ types below crossed with the normal types below, output pcl_subsym::SignedCurvature.
 * Other combinations: include <pcl_subsym/features/impl/signed_curvature.hpp>.
 */
#include <pcl_subsym/features/signed_curvature.h>
#include <pcl_subsym/features/impl/signed_curvature.hpp>

#ifndef PCL_NO_PRECOMPILE
#include <boost/preprocessor/expand.hpp>
#include <boost/preprocessor/seq/for_each_product.hpp>
#include <boost/preprocessor/seq/to_tuple.hpp>

// A curated subset of PCL_XYZ_POINT_TYPES × PCL_NORMAL_POINT_TYPES (the full product is
// well over a hundred instantiations and would dominate the library's build time).
#define PCL_SUBSYM_CURVATURE_XYZ_TYPES                                                                                 \
  (pcl::PointXYZ) (pcl::PointXYZI) (pcl::PointXYZRGB) (pcl::PointXYZRGBA) (pcl::PointNormal) (                         \
      pcl::PointXYZRGBNormal) (pcl::PointXYZINormal)
#define PCL_SUBSYM_CURVATURE_NORMAL_TYPES                                                                              \
  (pcl::Normal) (pcl::PointNormal) (pcl::PointXYZRGBNormal) (pcl::PointXYZINormal)

#define PCL_SUBSYM_CURVATURE_INSTANTIATE_IMPL(r, product)                                                              \
  BOOST_PP_EXPAND (PCL_SUBSYM_INSTANTIATE_SignedCurvatureEstimation BOOST_PP_SEQ_TO_TUPLE (product))

BOOST_PP_SEQ_FOR_EACH_PRODUCT (
    PCL_SUBSYM_CURVATURE_INSTANTIATE_IMPL,
    (PCL_SUBSYM_CURVATURE_XYZ_TYPES)(PCL_SUBSYM_CURVATURE_NORMAL_TYPES)((pcl_subsym::SignedCurvature)))
#endif // PCL_NO_PRECOMPILE
