/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The custom point types of the library, in PCL's manner (pcl/point_types.h):
 * 16-byte aligned, registered in the global namespace so that pcl::io, pcl::copyPointCloud
 * and the rest of PCL handle them. The field order of each registration is the field
 * order of the files the tools write (see the README's file descriptions).
 */
#pragma once

#include <pcl/point_types.h>
#include <pcl/register_point_struct.h>

#include <cstdint>

namespace pcl_subsym
{

/** \brief Signed principal curvatures of a surface point (the feature of
  * SignedCurvatureEstimation).
  *
  * kmax is the principal curvature of largest magnitude, kmin the other one, both signed
  * with respect to the point's normal: with outward normals a sphere of radius r has
  * kmax = kmin = +1/r, a ridge (convex crease) has kmax > 0 and a valley kmax < 0.
  * (dx, dy, dz) is the unit principal direction of kmax, in the tangent plane.
  * Invalid estimates are NaN.
  * \note Berner et al. 2011, §4.1 ("principal curvature values and directions ... by
  * moving-least-squares fitting [DB02]").
  */
struct EIGEN_ALIGN16 SignedCurvature
{
  float kmax;
  float kmin;
  union {
    float direction[3];
    struct
    {
      float dx;
      float dy;
      float dz;
    };
  };
  PCL_MAKE_ALIGNED_OPERATOR_NEW
};

/** \brief A position with its signed curvature: the rows of `curvature.pcd`. */
struct EIGEN_ALIGN16 PointSignedCurvature
{
  PCL_ADD_POINT4D;
  float kmax;
  float kmin;
  float dx;
  float dy;
  float dz;
  PCL_MAKE_ALIGNED_OPERATOR_NEW
};

/** \brief A thinned crease point: the rows of `creases.pcd`.
  * kind is +1 on ridges, -1 on valleys; edge is the feature-graph edge the point lies on,
  * -1 at nodes (and before a graph exists). */
struct EIGEN_ALIGN16 CreasePoint
{
  PCL_ADD_POINT4D;
  std::int32_t kind;
  std::int32_t edge;
  PCL_MAKE_ALIGNED_OPERATOR_NEW
};

/** \brief Ground truth of a synthetic scene, one per output point: the rows of
  * `PREFIX.pcd` written by pcl_subsym_synth.
  * (x, y, z) is the clean, noise-free position; instance is 0 for background, else the
  * instance id; (tu, tv, tw) are template coordinates: points of two instances with equal
  * template coordinates correspond (NaN on background). */
struct EIGEN_ALIGN16 PointSynthTruth
{
  PCL_ADD_POINT4D;
  std::int32_t instance;
  float tu;
  float tv;
  float tw;
  PCL_MAKE_ALIGNED_OPERATOR_NEW
};

/** \brief Detection result per input point: the rows of `labels.pcd`.
  * label is 0 outside instances, else the instance's label (unique in the file); group is
  * -1 or the group id; (u, v, w) is the corresponding point on the group's reference
  * instance, in input coordinates (NaN outside instances). */
struct EIGEN_ALIGN16 PointInstanceLabel
{
  PCL_ADD_POINT4D;
  std::uint32_t label;
  std::int32_t group;
  float u;
  float v;
  float w;
  PCL_MAKE_ALIGNED_OPERATOR_NEW
};

/** \brief The local shape descriptor of the semi-supervised mode
  * (IntrinsicDescriptorEstimation): a histogram of intrinsic (geodesic) distances to the
  * samples in a ball and a few moments of the ball that a normalised histogram cannot
  * see (see the estimator for the layout). NaN when the ball is too small. */
struct IntrinsicDescriptor
{
  static constexpr int kSize = 19;
  float descriptor[kSize];
  static constexpr int
  descriptorSize ()
  {
    return kSize;
  }
  PCL_MAKE_ALIGNED_OPERATOR_NEW
};

} // namespace pcl_subsym

// clang-format off
POINT_CLOUD_REGISTER_POINT_STRUCT (pcl_subsym::SignedCurvature,
  (float, kmax, kmax)
  (float, kmin, kmin)
  (float, dx, dx)
  (float, dy, dy)
  (float, dz, dz))

POINT_CLOUD_REGISTER_POINT_STRUCT (pcl_subsym::PointSignedCurvature,
  (float, x, x)
  (float, y, y)
  (float, z, z)
  (float, kmax, kmax)
  (float, kmin, kmin)
  (float, dx, dx)
  (float, dy, dy)
  (float, dz, dz))

POINT_CLOUD_REGISTER_POINT_STRUCT (pcl_subsym::CreasePoint,
  (float, x, x)
  (float, y, y)
  (float, z, z)
  (std::int32_t, kind, kind)
  (std::int32_t, edge, edge))

POINT_CLOUD_REGISTER_POINT_STRUCT (pcl_subsym::PointSynthTruth,
  (float, x, x)
  (float, y, y)
  (float, z, z)
  (std::int32_t, instance, instance)
  (float, tu, tu)
  (float, tv, tv)
  (float, tw, tw))

POINT_CLOUD_REGISTER_POINT_STRUCT (pcl_subsym::PointInstanceLabel,
  (float, x, x)
  (float, y, y)
  (float, z, z)
  (std::uint32_t, label, label)
  (std::int32_t, group, group)
  (float, u, u)
  (float, v, v)
  (float, w, w))
POINT_CLOUD_REGISTER_POINT_STRUCT (pcl_subsym::IntrinsicDescriptor,
  (float[19], descriptor, descriptor))
// clang-format on

/** \brief The point types the library's templates are compiled for, as Boost.PP sequences
  * in the manner of PCL's PCL_XYZ_POINT_TYPES, for PCL_INSTANTIATE and
  * PCL_INSTANTIATE_PRODUCT (pcl/impl/instantiate.hpp). They are a curated subset: the
  * plain, coloured, intensity and normal variants a pipeline carries; PCL's full products
  * are well over a hundred instantiations a class and would dominate the build. Another
  * type needs the class's impl/<class>.hpp included (or PCL_NO_PRECOMPILE defined). */
#define PCL_SUBSYM_XYZ_POINT_TYPES                                                                                     \
  (pcl::PointXYZ) (pcl::PointXYZI) (pcl::PointXYZRGB) (pcl::PointXYZRGBA) (pcl::PointNormal) (                         \
      pcl::PointXYZRGBNormal) (pcl::PointXYZINormal)
/** \brief ... and the types that carry normals (PCL_NORMAL_POINT_TYPES' subset). */
#define PCL_SUBSYM_NORMAL_POINT_TYPES (pcl::Normal) (pcl::PointNormal) (pcl::PointXYZRGBNormal) (pcl::PointXYZINormal)
