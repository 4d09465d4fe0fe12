/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Explicit instantiations of SubspaceRegistration for the common point types: the
 * source types below crossed with the target types below. Other combinations: include
 * <pcl_subsym/subspace/impl/subspace_registration.hpp>.
 */
#include <pcl_subsym/subspace/subspace_registration.h>
#include <pcl_subsym/subspace/impl/subspace_registration.hpp>

#ifndef PCL_NO_PRECOMPILE
#include <boost/preprocessor/expand.hpp>
#include <boost/preprocessor/seq/for_each_product.hpp>
#include <boost/preprocessor/seq/to_tuple.hpp>

// A curated subset of PCL_XYZ_POINT_TYPES (sources: any XYZ type, whose other fields ride
// along) × the XYZ and normal types (targets: with normals for point-to-plane).
#define PCL_SUBSYM_SUBSPACE_SOURCE_TYPES                                                                               \
  (pcl::PointXYZ) (pcl::PointXYZI) (pcl::PointXYZRGB) (pcl::PointXYZRGBA) (pcl::PointNormal) (                         \
      pcl::PointXYZRGBNormal) (pcl::PointXYZINormal)
#define PCL_SUBSYM_SUBSPACE_TARGET_TYPES                                                                               \
  (pcl::PointXYZ) (pcl::PointNormal) (pcl::PointXYZRGBNormal) (pcl::PointXYZINormal)

#define PCL_SUBSYM_SUBSPACE_INSTANTIATE_IMPL(r, product)                                                               \
  BOOST_PP_EXPAND (PCL_SUBSYM_INSTANTIATE_SubspaceRegistration BOOST_PP_SEQ_TO_TUPLE (product))

BOOST_PP_SEQ_FOR_EACH_PRODUCT (PCL_SUBSYM_SUBSPACE_INSTANTIATE_IMPL,
                               (PCL_SUBSYM_SUBSPACE_SOURCE_TYPES)(PCL_SUBSYM_SUBSPACE_TARGET_TYPES))
#endif // PCL_NO_PRECOMPILE
