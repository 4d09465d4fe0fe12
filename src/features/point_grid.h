/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * A uniform hash grid over points for fixed-radius queries, shared by the crease and graph
 * stages (private to the library, not installed). A kd-tree answers the same queries; the
 * stages need thousands of queries at arbitrary positions over a few thousand crease
 * points, where a grid whose cell is the query radius is simpler and faster.
 */
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <vector>

namespace pcl_subsym
{
namespace detail
{

/** \brief Uniform grid over points for fixed-radius queries. */
class Grid
{
public:
  Grid (const std::vector<Eigen::Vector3f>& positions, float cell) : inv_cell_ (1.0f / cell)
  {
    for (std::size_t i = 0; i < positions.size (); ++i)
      cells_[key (cellOf (positions[i]))].push_back (static_cast<int> (i));
  }

  /** \brief Calls f(j) for every point j in the 27 cells around p (j ascending per cell). */
  template <typename F>
  void
  forEachNear (const Eigen::Vector3f& p, F f) const
  {
    const Eigen::Vector3i c = cellOf (p);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = cells_.find (key (c + Eigen::Vector3i (dx, dy, dz)));
          if (it == cells_.end ())
            continue;
          for (const int j : it->second)
            f (j);
        }
  }

private:
  Eigen::Vector3i
  cellOf (const Eigen::Vector3f& p) const
  {
    return Eigen::Vector3i (static_cast<int> (std::floor (p[0] * inv_cell_)),
                            static_cast<int> (std::floor (p[1] * inv_cell_)),
                            static_cast<int> (std::floor (p[2] * inv_cell_)));
  }

  static std::uint64_t
  key (const Eigen::Vector3i& c)
  {
    const std::uint64_t mask = (1u << 21) - 1;
    return ((static_cast<std::uint64_t> (c[0]) & mask) << 42) | ((static_cast<std::uint64_t> (c[1]) & mask) << 21) |
           (static_cast<std::uint64_t> (c[2]) & mask);
  }

  const float inv_cell_;
  std::unordered_map<std::uint64_t, std::vector<int>> cells_;
};

} // namespace detail
} // namespace pcl_subsym
