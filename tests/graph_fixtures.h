/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Hand-made feature graphs for the graph matching tests: a builder that places nodes and
 * densely sampled polylines (every polyline point gets a unique "crease point" index, so
 * pcl::Correspondences can be checked), and parametric patterns placed by an affine map:
 *
 *   window   a rectangle (valley sill, ridge sides and lintel) with a semicircular arch
 *            on the lintel and a keystone spur on the apex: 7 edges, nodes of degree
 *            2, 2, 3, 3, 3, 1; optional: no spur, sill split in two by a degree-2 node;
 *   panel    an asymmetric straight-edged pattern (off-centre mullion, spur on one side)
 *            for exact arc-length checks under general affine maps;
 *   door, line   distractors.
 *
 * Every angle at a node of a window is between axis-aligned tangents, so it survives
 * axis-aligned non-uniform scaling; the arches are sampled uniformly in angle, i.e. by
 * arc length as long as the map is a similarity.
 */
#pragma once

#include <pcl_subsym/features/feature_graph.h>

#include "analytic_shapes.h"

#include <Eigen/Geometry>

#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

namespace pcl_subsym
{
namespace test
{

constexpr double kGraphPi = M_PI;

/** \brief Builds a FeatureGraph by hand; point indices are allocated consecutively and
  * their positions remembered. */
struct GraphBuilder
{
  FeatureGraph graph;
  std::vector<Eigen::Vector3f> points; // position of every crease point index

  int
  addNode (const Eigen::Vector3f& p)
  {
    FeatureGraph::Node n;
    n.position = p;
    n.point_index = static_cast<int> (points.size ());
    points.push_back (p);
    graph.nodes.push_back (n);
    return (static_cast<int> (graph.nodes.size ()) - 1);
  }

  /** \brief Edge a → b through the interior points (already in world coordinates). */
  int
  addEdge (int a, int b, int kind, float curvature, const std::vector<Eigen::Vector3f>& interior)
  {
    FeatureGraph::Edge e;
    e.source = a;
    e.target = b;
    e.kind = kind;
    e.curvature = curvature;
    e.polyline.push_back (graph.nodes[a].position);
    e.indices.push_back (graph.nodes[a].point_index);
    for (const auto& p : interior) {
      e.polyline.push_back (p);
      e.indices.push_back (static_cast<int> (points.size ()));
      points.push_back (p);
    }
    e.polyline.push_back (graph.nodes[b].position);
    e.indices.push_back (graph.nodes[b].point_index);
    graph.edges.push_back (e);
    return (static_cast<int> (graph.edges.size ()) - 1);
  }

  void
  finish (float tangent_length = 0.03f)
  {
    graph.updateAttributes (tangent_length);
  }
};

/** \brief Interior points of the straight template segment a → b, mapped by F. */
inline std::vector<Eigen::Vector3f>
segmentPoints (const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Affine3f& F, float step)
{
  const int n = std::max (1, static_cast<int> (std::ceil ((b - a).norm () / step)));
  std::vector<Eigen::Vector3f> out;
  for (int k = 1; k < n; ++k)
    out.push_back (F * (a + (b - a) * (static_cast<float> (k) / n)));
  return (out);
}

/** \brief Interior points of the template circle arc (centre c, radius r, angles t0→t1). */
inline std::vector<Eigen::Vector3f>
arcPoints (const Eigen::Vector3f& c, float r, float t0, float t1, const Eigen::Affine3f& F, float step)
{
  const int n = std::max (2, static_cast<int> (std::ceil (std::abs (t1 - t0) * r / step)));
  std::vector<Eigen::Vector3f> out;
  for (int k = 1; k < n; ++k) {
    const float t = t0 + (t1 - t0) * (static_cast<float> (k) / n);
    out.push_back (F * (c + r * Eigen::Vector3f (std::cos (t), std::sin (t), 0.0f)));
  }
  return (out);
}

/** \brief Edges of one placed pattern by role (-1 when absent), and all its edges. */
struct PatternInstance
{
  std::vector<int> role_edge;
  std::vector<int> edges;
  std::vector<int> nodes;
  Eigen::Affine3f transform = Eigen::Affine3f::Identity ();
};

/** \brief Window roles. */
enum WindowRole {
  kSill = 0,   // P0 → P1 (valley); the first half when split
  kRight = 1,  // P1 → P2
  kLintel = 2, // P2 → P3
  kLeft = 3,   // P3 → P0
  kArch1 = 4,  // P2 → K
  kArch2 = 5,  // K → P3
  kSpur = 6,   // K → T (valley)
  kSill2 = 7,  // X → P1, second half of a split sill
  kWindowRoles = 8
};

struct WindowOptions
{
  bool spur = true;
  bool split_sill = false;
  float split_at = 0.5f;
  float curvature_scale = 1.0f;
  float step = 0.01f;
};

/** \brief The window template (unit square, arch radius 0.5, spur 0.3) mapped by F. */
inline PatternInstance
addWindow (GraphBuilder& b, const Eigen::Affine3f& F, const WindowOptions& opt = WindowOptions ())
{
  PatternInstance w;
  w.transform = F;
  w.role_edge.assign (kWindowRoles, -1);
  const float s = opt.step;
  const Eigen::Vector3f p0 (0, 0, 0), p1 (1, 0, 0), p2 (1, 1, 0), p3 (0, 1, 0), k (0.5f, 1.5f, 0), t (0.5f, 1.8f, 0);
  const int n0 = b.addNode (F * p0), n1 = b.addNode (F * p1), n2 = b.addNode (F * p2), n3 = b.addNode (F * p3),
            nk = b.addNode (F * k);
  w.nodes = {n0, n1, n2, n3, nk};
  const float kr = 1.0f * opt.curvature_scale, kv = -1.0f * opt.curvature_scale;
  if (opt.split_sill) {
    const Eigen::Vector3f x (opt.split_at, 0, 0);
    const int nx = b.addNode (F * x);
    w.nodes.push_back (nx);
    w.role_edge[kSill] = b.addEdge (n0, nx, -1, kv, segmentPoints (p0, x, F, s));
    w.role_edge[kSill2] = b.addEdge (nx, n1, -1, kv, segmentPoints (x, p1, F, s));
  }
  else
    w.role_edge[kSill] = b.addEdge (n0, n1, -1, kv, segmentPoints (p0, p1, F, s));
  w.role_edge[kRight] = b.addEdge (n1, n2, +1, kr, segmentPoints (p1, p2, F, s));
  w.role_edge[kLintel] = b.addEdge (n2, n3, +1, kr, segmentPoints (p2, p3, F, s));
  w.role_edge[kLeft] = b.addEdge (n3, n0, +1, kr, segmentPoints (p3, p0, F, s));
  const Eigen::Vector3f c (0.5f, 1.0f, 0);
  w.role_edge[kArch1] = b.addEdge (n2, nk, +1, 0.9f * kr, arcPoints (c, 0.5f, 0.0f, 0.5f * kGraphPi, F, s));
  w.role_edge[kArch2] = b.addEdge (nk, n3, +1, 0.9f * kr, arcPoints (c, 0.5f, 0.5f * kGraphPi, kGraphPi, F, s));
  if (opt.spur) {
    const int nt = b.addNode (F * t);
    w.nodes.push_back (nt);
    w.role_edge[kSpur] = b.addEdge (nk, nt, -1, 0.7f * kv, segmentPoints (k, t, F, s));
  }
  for (const int e : w.role_edge)
    if (e >= 0)
      w.edges.push_back (e);
  return (w);
}

/** \brief Asymmetric straight pattern: unit square with a mullion at x = 0.3 and a spur
  * from the right side at y = 0.6 (9 edges). */
inline PatternInstance
addPanel (GraphBuilder& b, const Eigen::Affine3f& F, float step = 0.01f)
{
  PatternInstance w;
  w.transform = F;
  const Eigen::Vector3f q0 (0, 0, 0), m0 (0.3f, 0, 0), q1 (1, 0, 0), s (1, 0.6f, 0), q2 (1, 1, 0), m1 (0.3f, 1, 0),
      q3 (0, 1, 0), s2 (1.4f, 0.6f, 0);
  const int a = b.addNode (F * q0), bm = b.addNode (F * m0), c = b.addNode (F * q1), d = b.addNode (F * s),
            e = b.addNode (F * q2), f = b.addNode (F * m1), g = b.addNode (F * q3), h = b.addNode (F * s2);
  w.nodes = {a, bm, c, d, e, f, g, h};
  w.role_edge.push_back (b.addEdge (a, bm, -1, -1.0f, segmentPoints (q0, m0, F, step)));
  w.role_edge.push_back (b.addEdge (bm, c, -1, -1.0f, segmentPoints (m0, q1, F, step)));
  w.role_edge.push_back (b.addEdge (c, d, +1, 1.0f, segmentPoints (q1, s, F, step)));
  w.role_edge.push_back (b.addEdge (d, e, +1, 1.0f, segmentPoints (s, q2, F, step)));
  w.role_edge.push_back (b.addEdge (e, f, +1, 1.2f, segmentPoints (q2, m1, F, step)));
  w.role_edge.push_back (b.addEdge (f, g, +1, 1.2f, segmentPoints (m1, q3, F, step)));
  w.role_edge.push_back (b.addEdge (g, a, +1, 1.0f, segmentPoints (q3, q0, F, step)));
  w.role_edge.push_back (b.addEdge (bm, f, -1, -0.8f, segmentPoints (m0, m1, F, step)));
  w.role_edge.push_back (b.addEdge (d, h, -1, -0.6f, segmentPoints (s, s2, F, step)));
  w.edges = w.role_edge;
  return (w);
}

/** \brief A straight line a → b (world coordinates). */
inline int
addLine (GraphBuilder& b, const Eigen::Vector3f& p, const Eigen::Vector3f& q, int kind, float curvature,
         float step = 0.01f)
{
  const int n0 = b.addNode (p), n1 = b.addNode (q);
  return (b.addEdge (n0, n1, kind, curvature, segmentPoints (p, q, Eigen::Affine3f::Identity (), step)));
}

/** \brief A plain rectangle door (w × h at origin o): valley sill, ridge sides/top. */
inline std::vector<int>
addDoor (GraphBuilder& b, const Eigen::Vector3f& o, float w, float h, float step = 0.01f)
{
  const Eigen::Affine3f I = Eigen::Affine3f::Identity ();
  const Eigen::Vector3f a = o, c = o + Eigen::Vector3f (w, 0, 0), d = o + Eigen::Vector3f (w, h, 0),
                        e = o + Eigen::Vector3f (0, h, 0);
  const int na = b.addNode (a), nc = b.addNode (c), nd = b.addNode (d), ne = b.addNode (e);
  return {b.addEdge (na, nc, -1, -1.0f, segmentPoints (a, c, I, step)),
          b.addEdge (nc, nd, +1, 1.0f, segmentPoints (c, d, I, step)),
          b.addEdge (nd, ne, +1, 1.0f, segmentPoints (d, e, I, step)),
          b.addEdge (ne, na, +1, 1.0f, segmentPoints (e, a, I, step))};
}

/** \brief Axis-aligned scale, then rotation, then translation. */
inline Eigen::Affine3f
placement (float sx, float sy, const Eigen::Matrix3f& R, const Eigen::Vector3f& t)
{
  Eigen::Affine3f F = Eigen::Affine3f::Identity ();
  F.linear () = R * Eigen::Vector3f (sx, sy, 1.0f).asDiagonal ();
  F.translation () = t;
  return (F);
}

/** \brief The 12-window facade of the tests: 3 rows × 4 columns, widths 0.8–1.2, heights
  * 0.9–1.5, plus a long cornice line and a door of very different proportions.
  * options(i) gives the options of window i; rotation(i) its rotation. */
struct Facade
{
  GraphBuilder builder;
  std::vector<PatternInstance> windows;
  std::vector<int> distractor_edges;
  std::vector<int> window_of; // per edge: window id or -1
  std::vector<int> role_of;   // per edge: window role or -1
};

template <typename OptionsF, typename RotationF>
Facade
makeFacade (int count, int columns, OptionsF options, RotationF rotation, bool distractors = true)
{
  Facade f;
  for (int i = 0; i < count; ++i) {
    const float sx = 0.8f + 0.4f * static_cast<float> ((i * 7) % 12) / 11.0f;
    const float sy = 0.9f + 0.6f * static_cast<float> ((i * 5) % 12) / 11.0f;
    const Eigen::Vector3f t (3.0f * (i % columns), 4.0f * (i / columns), 0.0f);
    f.windows.push_back (addWindow (f.builder, placement (sx, sy, rotation (i), t), options (i)));
  }
  if (distractors) {
    const float top = 4.0f * ((count + columns - 1) / columns) + 0.5f;
    f.distractor_edges.push_back (
        addLine (f.builder, Eigen::Vector3f (-1.0f, top, 0.0f), Eigen::Vector3f (14.0f, top, 0.0f), +1, 1.0f));
    for (const int e : addDoor (f.builder, Eigen::Vector3f (-3.0f, 0.0f, 0.0f), 1.0f, 2.6f))
      f.distractor_edges.push_back (e);
  }
  f.builder.finish ();
  const std::size_t m = f.builder.graph.edges.size ();
  f.window_of.assign (m, -1);
  f.role_of.assign (m, -1);
  for (std::size_t w = 0; w < f.windows.size (); ++w)
    for (int r = 0; r < static_cast<int> (f.windows[w].role_edge.size ()); ++r)
      if (f.windows[w].role_edge[r] >= 0) {
        f.window_of[f.windows[w].role_edge[r]] = static_cast<int> (w);
        f.role_of[f.windows[w].role_edge[r]] = r;
      }
  return (f);
}

} // namespace test
} // namespace pcl_subsym
