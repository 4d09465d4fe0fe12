/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Explicit instantiations of SignedCurvatureEstimation for the common point types: the
 * XYZ types below crossed with the normal types below, output pcl_subsym::SignedCurvature.
 * Other combinations: include <pcl_subsym/features/impl/signed_curvature.hpp>.
 */
#include <pcl_subsym/features/signed_curvature.h>
#include <pcl_subsym/features/impl/signed_curvature.hpp>

#include <pcl_subsym/point_types.h>

#include <pcl/impl/instantiate.hpp>

// PCL_INSTANTIATE_PRODUCT names the instantiation macro PCL_INSTANTIATE_<template>.
#define PCL_INSTANTIATE_SignedCurvatureEstimation PCL_SUBSYM_INSTANTIATE_SignedCurvatureEstimation
PCL_INSTANTIATE_PRODUCT (SignedCurvatureEstimation,
                         (PCL_SUBSYM_XYZ_POINT_TYPES)(PCL_SUBSYM_NORMAL_POINT_TYPES)((pcl_subsym::SignedCurvature)))
