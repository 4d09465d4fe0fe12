/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * What a thread count of 0 means, for every class of the library.
 */
#pragma once

#ifdef _OPENMP
#include <omp.h>
#endif

namespace pcl_subsym
{

/** \brief The worker threads to run on when `requested` were asked for: the request
  * itself, or every core of the machine for 0 (as PCL's setNumberOfThreads (0)); 1
  * without OpenMP. No result of the library depends on it. */
inline unsigned int
threadCount (unsigned int requested)
{
#ifdef _OPENMP
  return (requested > 0 ? requested : static_cast<unsigned int> (omp_get_num_procs ()));
#else
  (void)requested;
  return (1);
#endif
}

/** \brief The same for the options structs' int counts (a negative count means 0). */
inline int
threadCount (int requested)
{
  return (static_cast<int> (threadCount (static_cast<unsigned int> (requested > 0 ? requested : 0))));
}

} // namespace pcl_subsym
