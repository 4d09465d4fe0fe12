/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Medians and quantiles of a sample, for every stage that sets a scale or a threshold
 * robustly (the spacing, the noise, the crease threshold, the regions' sizes).
 */
#pragma once

#include <algorithm>
#include <cstddef>
#include <iterator>
#include <vector>

namespace pcl_subsym
{

/** \brief The k-th smallest of values (0-based, k < values.size ()), by
  * std::nth_element: values is reordered so that values[k] is that element, the ones
  * before it are not larger and the ones after it not smaller (callers may read the lower
  * part after the call). Linear time. */
template <typename T>
T
nthSmallest (std::vector<T>& values, std::size_t k)
{
  const auto kth = values.begin () + static_cast<std::ptrdiff_t> (k);
  std::nth_element (values.begin (), kth, values.end ());
  return (*kth);
}

/** \brief The median of a non-empty sample: its element of rank size/2, the upper one of
  * the two middle elements for an even size (no average, so the median of integers or
  * of positions is a value of the sample). Reorders values as nthSmallest does. */
template <typename T>
T
upperMedian (std::vector<T>& values)
{
  return (nthSmallest (values, values.size () / 2));
}

} // namespace pcl_subsym
