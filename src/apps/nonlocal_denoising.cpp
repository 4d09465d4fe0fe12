/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Explicit instantiations of NonLocalDenoising for the common point types. Other
 * types: include <pcl_subsym/apps/impl/nonlocal_denoising.hpp>.
 */
#include <pcl_subsym/apps/nonlocal_denoising.h>
#include <pcl_subsym/apps/impl/nonlocal_denoising.hpp>

#include <pcl_subsym/point_types.h>

#include <pcl/impl/instantiate.hpp>

// PCL_INSTANTIATE names the instantiation macro PCL_INSTANTIATE_<template>.
#define PCL_INSTANTIATE_NonLocalDenoising PCL_SUBSYM_INSTANTIATE_NonLocalDenoising
PCL_INSTANTIATE (NonLocalDenoising, PCL_SUBSYM_XYZ_POINT_TYPES)
