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

// PCL_INSTANTIATE names the instantiation macro PCL_INSTANTIATE_<template>.
#define PCL_INSTANTIATE_TpsWarper PCL_SUBSYM_INSTANTIATE_TpsWarper
PCL_INSTANTIATE (TpsWarper, PCL_SUBSYM_XYZ_POINT_TYPES)
