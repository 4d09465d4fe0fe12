/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The one colour per label that every picture and labels.ply use, so an instance has
 * the same colour in the PLY a viewer opens and in the PNG pcl_subsym_render draws.
 */
#pragma once

#include <pcl/common/colors.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

namespace pcl_subsym
{
namespace tools
{

/** \brief PCL's Glasbey table (256 colours chosen to be told apart, neighbours most of
  * all) for ids 1, 2, …, cycling; id ≤ 0 (no label) is grey. The table's few greys (its
  * 9th entry is 153 153 153) are left out, so that no instance looks unlabelled: a colour
  * is kept when its channels spread by at least 40. */
inline std::array<std::uint8_t, 3>
labelColour (long id)
{
  if (id <= 0)
    return {160, 160, 160};
  static const std::vector<std::array<std::uint8_t, 3>> table = [] {
    std::vector<std::array<std::uint8_t, 3>> t;
    for (std::size_t i = 0; i < pcl::GlasbeyLUT::size (); ++i) {
      const pcl::RGB c = pcl::GlasbeyLUT::at (i);
      if (std::max ({c.r, c.g, c.b}) - std::min ({c.r, c.g, c.b}) >= 40)
        t.push_back ({c.r, c.g, c.b});
    }
    return t;
  }();
  return table[static_cast<std::size_t> (id - 1) % table.size ()];
}

} // namespace tools
} // namespace pcl_subsym
