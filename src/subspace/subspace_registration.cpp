/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Explicit instantiations of SubspaceRegistration for the common point types: the
 * source types below crossed with the target types below. Other combinations: include
 * <pcl_subsym/subspace/impl/subspace_registration.hpp>.
 */
#include <pcl_subsym/subspace/subspace_registration.h>
#include <pcl_subsym/subspace/impl/subspace_registration.hpp>

#include <pcl_subsym/point_types.h>

#include <pcl/impl/instantiate.hpp>

// Sources: any XYZ type (its other fields ride along); targets: the XYZ and normal types
// (with normals for point-to-plane). PCL_INSTANTIATE_PRODUCT names the instantiation
// macro PCL_INSTANTIATE_<template>.
#define PCL_SUBSYM_SUBSPACE_TARGET_TYPES                                                                               \
  (pcl::PointXYZ) (pcl::PointNormal) (pcl::PointXYZRGBNormal) (pcl::PointXYZINormal)
#define PCL_INSTANTIATE_SubspaceRegistration PCL_SUBSYM_INSTANTIATE_SubspaceRegistration
PCL_INSTANTIATE_PRODUCT (SubspaceRegistration, (PCL_SUBSYM_XYZ_POINT_TYPES)(PCL_SUBSYM_SUBSPACE_TARGET_TYPES))
