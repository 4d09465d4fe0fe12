/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Explicit instantiations of ShapeCompletion for the common point types. Other
 * types: include <pcl_subsym/apps/impl/shape_completion.hpp>.
 */
#include <pcl_subsym/apps/shape_completion.h>
#include <pcl_subsym/apps/impl/shape_completion.hpp>

#include <pcl_subsym/point_types.h>

#include <pcl/impl/instantiate.hpp>

// PCL_INSTANTIATE names the instantiation macro PCL_INSTANTIATE_<template>.
#define PCL_INSTANTIATE_ShapeCompletion PCL_SUBSYM_INSTANTIATE_ShapeCompletion
PCL_INSTANTIATE (ShapeCompletion, PCL_SUBSYM_XYZ_POINT_TYPES)
