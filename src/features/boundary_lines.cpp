/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * BoundaryLines: the tracing of boundary points into lines (detail::traceBoundaries),
 * mergeSkeletons, and the instantiations for the common point types.
 * Other combinations: include <pcl_subsym/features/impl/boundary_lines.hpp>.
 */
#include <pcl_subsym/features/boundary_lines.h>
#include <pcl_subsym/features/impl/boundary_lines.hpp>

#include "point_grid.h"

#include <pcl/point_types.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <limits>

namespace pcl_subsym
{
namespace detail
{
namespace
{

/** \brief The walk of one border line over the boundary points (see BoundaryLines). */
class BorderWalk
{
public:
  BorderWalk (const std::vector<Eigen::Vector3f>& positions, const std::vector<Eigen::Vector3f>& normals,
              const std::vector<Eigen::Vector3f>& inward, const std::vector<int>& points, float step)
    : positions_ (positions)
    , normals_ (normals)
    , inward_ (inward)
    , points_ (points)
    , step_ (step)
    , grid_ (gather (positions, points), 4.5f * step)
    , claim_grid_ (gather (positions, points), 1.3f * step)
    , claimed_ (points.size (), 0)
  {}

  /** Local id of the next unclaimed point at or after `from`, or -1. */
  int
  nextSeed (int from) const
  {
    for (int k = from; k < static_cast<int> (points_.size ()); ++k)
      if (!claimed_[k])
        return (k);
    return (-1);
  }

  /** The line through seed (local ids, in order) and whether it closes on itself. */
  std::deque<int>
  trace (int seed, bool& closed)
  {
    std::deque<int> line (1, seed);
    claim (seed, tangent (seed));
    closed = false;
    const Eigen::Vector3f t0 = tangent (seed);
    for (int side = 0; side < 2 && !closed; ++side) {
      int cur = seed;
      Eigen::Vector3f t = side == 0 ? t0 : Eigen::Vector3f (-t0);
      for (;;) {
        const int target = line.size () >= 6 && side == 0 ? seed : -1;
        int next = stepFrom (cur, t, target, 2.5f, -0.342f); // up to 110° off t
        if (next < 0)
          next = stepFrom (cur, t, target, 4.5f, 0.866f); // a gap, bridged straight on
        if (next < 0)
          break;
        if (next == seed) {
          closed = true;
          break;
        }
        Eigen::Vector3f d = pos (next) - pos (cur);
        d.normalize ();
        Eigen::Vector3f tn = tangent (next);
        if (tn.dot (d) < 0.0f)
          tn = -tn;
        t = (d + tn).normalized ();
        if (side == 0)
          line.push_back (next);
        else
          line.push_front (next);
        claim (next, t);
        cur = next;
      }
    }
    return (line);
  }

  int
  global (int k) const
  {
    return (points_[k]);
  }

private:
  static std::vector<Eigen::Vector3f>
  gather (const std::vector<Eigen::Vector3f>& positions, const std::vector<int>& points)
  {
    std::vector<Eigen::Vector3f> out;
    out.reserve (points.size ());
    for (const int i : points)
      out.push_back (positions[i]);
    return (out);
  }

  const Eigen::Vector3f&
  pos (int k) const
  {
    return (positions_[points_[k]]);
  }

  /** The border direction n × inward (unit, zero where undefined). */
  Eigen::Vector3f
  tangent (int k) const
  {
    const Eigen::Vector3f t = normals_[points_[k]].cross (inward_[points_[k]]);
    return (t.norm () > 0.0f ? Eigen::Vector3f (t.normalized ()) : Eigen::Vector3f::Zero ());
  }

  /** k's vertex claims the boundary points of its cross-section: within half a step
    * along the line's direction t and 1.2 steps across it (the band of boundary points
    * is about a step wide), so no second line starts beside it and the next vertex can
    * be the next point along. */
  void
  claim (int k, const Eigen::Vector3f& t)
  {
    claimed_[k] = 1;
    const Eigen::Vector3f& p = pos (k);
    claim_grid_.forEachNear (p, [&] (int j) {
      const Eigen::Vector3f d = pos (j) - p;
      const float along = d.dot (t);
      if (std::abs (along) <= 0.5f * step_ && (d - along * t).squaredNorm () <= 1.44f * step_ * step_)
        claimed_[j] = 1;
    });
  }

  /** The unclaimed point (or `target`, the seed of a closing loop) nearest the point one
    * step ahead along t, within 110° of t and between half a step and 2.5 steps away (the
    * band of boundary points across a border holds about one point per step along it, so
    * the next one is often farther than a step). */
  int
  stepFrom (int cur, const Eigen::Vector3f& t, int target, float reach, float cos_max) const
  {
    const Eigen::Vector3f& p = pos (cur);
    const Eigen::Vector3f ahead = p + step_ * t;
    const float lo2 = 0.25f * step_ * step_, hi2 = reach * reach * step_ * step_;
    int best = -1;
    float best_d2 = std::numeric_limits<float>::max ();
    grid_.forEachNear (p, [&] (int j) {
      if (claimed_[j] && j != target)
        return;
      const Eigen::Vector3f d = pos (j) - p;
      const float d2 = d.squaredNorm ();
      if (d2 < (j == target ? 0.0f : lo2) || d2 > hi2 || d.dot (t) < cos_max * std::sqrt (d2))
        return;
      const float e2 = (pos (j) - ahead).squaredNorm ();
      if (e2 < best_d2 || (e2 == best_d2 && j < best)) {
        best = j;
        best_d2 = e2;
      }
    });
    return (best);
  }

  const std::vector<Eigen::Vector3f>& positions_;
  const std::vector<Eigen::Vector3f>& normals_;
  const std::vector<Eigen::Vector3f>& inward_;
  const std::vector<int>& points_;
  const float step_;
  const Grid grid_;       // cells of the longest step (4.5 steps, a bridged gap)
  const Grid claim_grid_; // cells of the claim reach (1.3 steps: 0.5 along, 1.2 across)
  std::vector<char> claimed_;
};

/** \brief A traced line: its vertices (point ids) and whether it is closed. */
struct TracedLine
{
  std::deque<int> points;
  bool closed = false;
};

/** \brief Unit direction of a line at one end, pointing out of the line (zero when the
  * line is too short). */
Eigen::Vector3f
endDirection (const std::vector<Eigen::Vector3f>& positions, const std::deque<int>& line, bool back)
{
  if (line.size () < 3)
    return (Eigen::Vector3f::Zero ());
  const std::size_t n = line.size ();
  const Eigen::Vector3f d =
      back ? positions[line[n - 1]] - positions[line[n - 3]] : positions[line[0]] - positions[line[2]];
  return (d.norm () > 0.0f ? Eigen::Vector3f (d.normalized ()) : Eigen::Vector3f::Zero ());
}

/** \brief Joins line ends across gaps of up to `reach` where both ends point at each
  * other (within 60°), closest pairs first; a line of 8 or more vertices whose two ends
  * are that close is closed. A walk
  * stops where the random band of boundary points leaves no point within its reach, and
  * the line seeded later runs on from there. */
void
joinLines (const std::vector<Eigen::Vector3f>& positions, float reach, std::vector<TracedLine>& lines)
{
  for (;;) {
    float best = reach;
    int bl = -1, bm = -1;
    bool bl_back = false, bm_back = false;
    for (std::size_t l = 0; l < lines.size (); ++l)
      for (std::size_t m = l; m < lines.size (); ++m)
        for (int lb = 0; lb < 2; ++lb)
          for (int mb = 0; mb < 2; ++mb) {
            const auto& a = lines[l];
            const auto& b = lines[m];
            if (a.closed || b.closed || a.points.empty () || b.points.empty ())
              continue;
            if (l == m && (lb == mb || a.points.size () < 8))
              continue;
            const int pa = lb ? a.points.back () : a.points.front ();
            const int pb = mb ? b.points.back () : b.points.front ();
            const Eigen::Vector3f g = positions[pb] - positions[pa];
            const float d = g.norm ();
            if (!(d < best))
              continue;
            // The two ends of one long line close it whichever way they point (the walks
            // from its seed may have run a little past each other).
            const Eigen::Vector3f da = endDirection (positions, a.points, lb),
                                  db = endDirection (positions, b.points, mb);
            if (l != m && (g.dot (da) < 0.5f * d || -g.dot (db) < 0.5f * d))
              continue;
            best = d;
            bl = static_cast<int> (l);
            bm = static_cast<int> (m);
            bl_back = lb;
            bm_back = mb;
          }
    if (bl < 0)
      return;
    if (bl == bm) {
      lines[bl].closed = true;
      continue;
    }
    TracedLine& a = lines[bl];
    TracedLine& b = lines[bm];
    if (!bl_back)
      std::reverse (a.points.begin (), a.points.end ());
    if (bm_back)
      std::reverse (b.points.begin (), b.points.end ());
    a.points.insert (a.points.end (), b.points.begin (), b.points.end ());
    b.points.clear ();
  }
}

} // namespace

///////////////////////////////////////////////////////////////////////////////////////////
void
traceBoundaries (const std::vector<Eigen::Vector3f>& positions, const std::vector<Eigen::Vector3f>& normals,
                 const std::vector<Eigen::Vector3f>& inward, const std::vector<char>& boundary,
                 const std::vector<signed char>& sides, bool keep_open, float step, int min_vertices,
                 float radius, CreaseSkeleton& skeleton)
{
  skeleton.clear ();
  skeleton.radius = radius;
  if (!(step > 0.0f))
    return;
  std::vector<int> points;
  for (std::size_t i = 0; i < boundary.size (); ++i)
    if (boundary[i])
      points.push_back (static_cast<int> (i));
  if (points.empty ())
    return;
  BorderWalk walk (positions, normals, inward, points, step);
  std::vector<TracedLine> lines;
  for (int seed = walk.nextSeed (0); seed >= 0; seed = walk.nextSeed (seed + 1)) {
    TracedLine line;
    for (const int k : walk.trace (seed, line.closed))
      line.points.push_back (walk.global (k));
    lines.push_back (std::move (line));
  }
  joinLines (positions, 4.5f * step, lines);

  // With sides: each line is cut where its side changes (a hole's outline is occluding
  // along the wall's edge and open or a shadow elsewhere), after a majority filter over
  // 7 vertices (a vertex or two of the other side are the test's noise at a corner);
  // each run is a line of its own.
  struct Run
  {
    std::vector<int> points;
    bool closed;
    int kind;
  };
  std::vector<Run> runs;
  for (const auto& line : lines) {
    const int count = static_cast<int> (line.points.size ());
    if (count < std::max (2, min_vertices))
      continue;
    const bool closed = line.closed && count > 2;
    const std::vector<int> points (line.points.begin (), line.points.end ());
    if (sides.empty ()) {
      runs.push_back ({points, closed, 0});
      continue;
    }
    std::vector<int> side (count);
    for (int k = 0; k < count; ++k) {
      std::array<int, 3> votes{0, 0, 0};
      for (int o = -3; o <= 3; ++o) {
        int q = k + o;
        if (closed)
          q = (q + count) % count;
        if (q >= 0 && q < count)
          ++votes[sides[points[q]] + 1];
      }
      const int own = sides[points[k]] + 1;
      int best = own;
      for (int v = 0; v < 3; ++v)
        if (votes[v] > votes[best])
          best = v;
      side[k] = best - 1;
    }
    // Runs of one side; a closed line is walked from a change of side, if it has one.
    int begin = 0;
    if (closed)
      for (int k = 0; k < count; ++k)
        if (side[k] != side[(k + count - 1) % count]) {
          begin = k;
          break;
        }
    const bool uniform = std::all_of (side.begin (), side.end (), [&] (int x) { return x == side[0]; });
    for (int k = 0; k < count;) {
      const int s0 = side[(begin + k) % count];
      Run run{{}, closed && uniform, s0 == kOccludingEdge ? 1 : 0};
      while (k < count && side[(begin + k) % count] == s0)
        run.points.push_back (points[(begin + k++) % count]);
      if (s0 == kShadowEdge || (s0 == kOpenBorder && !keep_open) ||
          static_cast<int> (run.points.size ()) < std::max (2, min_vertices))
        continue;
      runs.push_back (std::move (run));
    }
  }

  int component = 0;
  for (const auto& run : runs) {
    const int count = static_cast<int> (run.points.size ());
    const int first = static_cast<int> (skeleton.size ());
    for (int k = 0; k < count; ++k) {
      const int i = run.points[k];
      skeleton.indices.push_back (i);
      skeleton.positions.push_back (positions[i]);
      skeleton.kinds.push_back (run.kind);
      skeleton.kmax.push_back (0.0f);
      skeleton.components.push_back (component);
      std::vector<int> nb;
      if (k > 0)
        nb.push_back (first + k - 1);
      if (k + 1 < count)
        nb.push_back (first + k + 1);
      if (run.closed && k == 0)
        nb.push_back (first + count - 1);
      if (run.closed && k + 1 == count)
        nb.push_back (first);
      skeleton.neighbours.push_back (std::move (nb));
    }
    ++component;
  }
}

} // namespace detail

///////////////////////////////////////////////////////////////////////////////////////////
CreaseSkeleton
mergeSkeletons (const CreaseSkeleton& a, const CreaseSkeleton& b)
{
  CreaseSkeleton out = a;
  const int offset = static_cast<int> (a.size ());
  int components = 0;
  for (const int c : a.components)
    components = std::max (components, c + 1);
  const bool centres = !a.centres.empty () || !b.centres.empty ();
  if (centres && out.centres.empty ())
    out.centres = a.positions;
  for (std::size_t i = 0; i < b.size (); ++i) {
    out.indices.push_back (b.indices[i]);
    out.positions.push_back (b.positions[i]);
    if (centres)
      out.centres.push_back (b.centres.empty () ? b.positions[i] : b.centres[i]);
    out.kinds.push_back (b.kinds[i]);
    out.kmax.push_back (b.kmax[i]);
    out.components.push_back (b.components[i] + components);
    std::vector<int> nb;
    for (const int j : b.neighbours[i])
      nb.push_back (j + offset);
    out.neighbours.push_back (std::move (nb));
  }
  if (!(out.radius > 0.0f))
    out.radius = b.radius;
  return (out);
}

} // namespace pcl_subsym

#include <pcl_subsym/point_types.h>

#include <pcl/impl/instantiate.hpp>

// A smaller set than the other classes': the border test runs on the scan's own points.
// PCL_INSTANTIATE_PRODUCT names the instantiation macro PCL_INSTANTIATE_<template>.
#define PCL_SUBSYM_BOUNDARY_XYZ_TYPES (pcl::PointXYZ) (pcl::PointXYZRGB) (pcl::PointNormal) (pcl::PointXYZRGBNormal)
#define PCL_SUBSYM_BOUNDARY_NORMAL_TYPES (pcl::Normal) (pcl::PointNormal)
#define PCL_INSTANTIATE_BoundaryLines PCL_SUBSYM_INSTANTIATE_BoundaryLines
PCL_INSTANTIATE_PRODUCT (BoundaryLines, (PCL_SUBSYM_BOUNDARY_XYZ_TYPES)(PCL_SUBSYM_BOUNDARY_NORMAL_TYPES))
