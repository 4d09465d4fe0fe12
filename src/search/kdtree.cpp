/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The one translation unit where PCL's k-d tree and FLANN's index are instantiated for
 * pcl_subsym::SerialL2. CMakeLists.txt compiles it with -fno-openmp, so that FLANN's
 * `#pragma omp parallel` around each search is ignored (see kdtree.h).
 */
#ifdef _OPENMP
#error "src/search/kdtree.cpp must be compiled without OpenMP (see CMakeLists.txt)"
#endif

#include <pcl_subsym/search/kdtree.h>

#include <pcl/kdtree/impl/kdtree_flann.hpp>
#include <pcl/search/impl/kdtree.hpp>

// Every type HasSerialKdTree lists.
#define PCL_SUBSYM_SERIAL_KDTREE(T)                                                                                    \
  template class pcl::KdTreeFLANN<T, pcl_subsym::SerialL2>;                                                            \
  template class pcl::search::KdTree<T, pcl_subsym::KdTree<T>>;
PCL_SUBSYM_SERIAL_KDTREE (pcl::PointXYZ)
PCL_SUBSYM_SERIAL_KDTREE (pcl::PointNormal)
PCL_SUBSYM_SERIAL_KDTREE (pcl::PointXYZRGBNormal)
PCL_SUBSYM_SERIAL_KDTREE (pcl::PointXYZINormal)
