/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The one colour per label that every picture and labels.ply use, so an instance has
 * the same colour in the PLY a viewer opens and in the PNG pcl_subsym_render draws.
 */
#pragma once

#include <pcl/common/colors.h>

#include <array>
#include <cstdint>

namespace pcl_subsym
{
namespace tools
{

/** \brief PCL's Glasbey table (256 colours chosen to be told apart, neighbours most of
  * all) for ids 1, 2, …, cycling after 256; id ≤ 0 (no label) is grey. */
inline std::array<std::uint8_t, 3>
labelColour (long id)
{
  if (id <= 0)
    return {160, 160, 160};
  const pcl::RGB c = pcl::GlasbeyLUT::at (static_cast<std::size_t> (id - 1) % pcl::GlasbeyLUT::size ());
  return {c.r, c.g, c.b};
}

} // namespace tools
} // namespace pcl_subsym
