/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Explicit instantiations of TpsWarper for the common point types. Other types: include
 * <pcl_subsym/dense/impl/tps_warper.hpp>.
 */
#include <pcl_subsym/dense/tps_warper.h>
#include <pcl_subsym/dense/impl/tps_warper.hpp>

#include <pcl_subsym/point_types.h>

#include <pcl/impl/instantiate.hpp>

// Every source type against the point types with normals as targets (pcl::Normal has no
// position). PCL_INSTANTIATE_PRODUCT names the instantiation macro PCL_INSTANTIATE_<template>.
#define PCL_SUBSYM_TPS_TARGET_TYPES (pcl::PointNormal) (pcl::PointXYZRGBNormal) (pcl::PointXYZINormal)
#define PCL_INSTANTIATE_TpsWarper PCL_SUBSYM_INSTANTIATE_TpsWarper
PCL_INSTANTIATE_PRODUCT (TpsWarper, (PCL_SUBSYM_XYZ_POINT_TYPES)(PCL_SUBSYM_TPS_TARGET_TYPES))
