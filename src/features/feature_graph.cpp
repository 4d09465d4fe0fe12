/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * FeatureGraph's attributes and the crease-point grouping of buildCreaseSkeleton, plus
 * the instantiations of buildCreaseSkeleton for the common point types. The extraction
 * steps are in feature_graph_extraction.cpp, the graph's files in io/graph_io.cpp.
 */
#include <pcl_subsym/features/feature_graph.h>
#include <pcl_subsym/features/impl/feature_graph.hpp>
#include <pcl_subsym/point_types.h>

#include "point_grid.h"

#include <pcl/impl/instantiate.hpp>
#include <pcl/point_types.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <utility>

namespace pcl_subsym
{

///////////////////////////////////////////////////////////////////////////////////////////
void
CreaseSkeleton::clear ()
{
  indices.clear ();
  positions.clear ();
  centres.clear ();
  kinds.clear ();
  kmax.clear ();
  components.clear ();
  neighbours.clear ();
  radius = 0.0f;
}

namespace
{

float
polylineLength (const std::vector<Eigen::Vector3f>& polyline)
{
  double length = 0.0;
  for (std::size_t k = 1; k < polyline.size (); ++k)
    length += (polyline[k] - polyline[k - 1]).norm ();
  return (static_cast<float> (length));
}

/** \brief Unit initial tangent of a polyline at its first point: the principal direction
  * of the points within arc length reach of it (at least the first two), oriented away
  * from the first point. */
Eigen::Vector3f
initialTangent (const std::vector<Eigen::Vector3f>& polyline, bool reversed, float reach)
{
  const std::size_t n = polyline.size ();
  auto at = [&] (std::size_t k) -> const Eigen::Vector3f& { return (reversed ? polyline[n - 1 - k] : polyline[k]); };
  std::size_t count = 1;
  float arc = 0.0f;
  for (std::size_t k = 1; k < n; ++k) {
    arc += (at (k) - at (k - 1)).norm ();
    if (k > 1 && arc > reach)
      break;
    count = k + 1;
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero ();
  for (std::size_t k = 0; k < count; ++k)
    mean += at (k).cast<double> ();
  mean /= static_cast<double> (count);
  const Eigen::Vector3d away = mean - at (0).cast<double> ();
  if (away.norm () <= 0.0)
    return (Eigen::Vector3f::Zero ());
  Eigen::Vector3d dir = away.normalized ();
  if (count > 2) {
    const std::size_t first = 0;
    Eigen::Vector3d centre = Eigen::Vector3d::Zero ();
    for (std::size_t k = first; k < count; ++k)
      centre += at (k).cast<double> ();
    centre /= static_cast<double> (count - first);
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
    for (std::size_t k = first; k < count; ++k) {
      const Eigen::Vector3d d = at (k).cast<double> () - centre;
      cov += d * d.transpose ();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es (cov);
    dir = es.eigenvectors ().col (2);
    if (dir.dot (away) < 0.0)
      dir = -dir;
  }
  return (dir.cast<float> ());
}

} // namespace

///////////////////////////////////////////////////////////////////////////////////////////
void
FeatureGraph::updateAttributes (float tangent_length)
{
  for (auto& node : nodes) {
    node.edges.clear ();
    node.degree = 0;
  }
  for (std::size_t e = 0; e < edges.size (); ++e) {
    Edge& edge = edges[e];
    nodes[edge.source].edges.push_back (static_cast<int> (e));
    nodes[edge.target].edges.push_back (static_cast<int> (e));
  }
  for (auto& node : nodes)
    node.degree = static_cast<int> (node.edges.size ());
  for (auto& edge : edges) {
    edge.length = polylineLength (edge.polyline);
    const float reach = std::min (tangent_length, 0.5f * edge.length);
    for (int end = 0; end < 2; ++end) {
      End& e = edge.ends[end];
      e.node = end == 0 ? edge.source : edge.target;
      e.degree = nodes[e.node].degree;
      e.tangent = initialTangent (edge.polyline, end == 1, reach);
      e.adjacent.clear ();
    }
  }
  // Edge ends at every node, in node.edges order (a self-loop: source end first).
  std::vector<std::pair<int, int>> ends;
  for (std::size_t v = 0; v < nodes.size (); ++v) {
    ends.clear ();
    const Node& node = nodes[v];
    for (std::size_t k = 0; k < node.edges.size (); ++k) {
      const int e = node.edges[k];
      const Edge& edge = edges[e];
      int end = edge.source == static_cast<int> (v) ? 0 : 1;
      if (edge.source == edge.target && k > 0 && node.edges[k - 1] == e)
        end = 1;
      ends.emplace_back (e, end);
    }
    for (const auto& a : ends) {
      End& from = edges[a.first].ends[a.second];
      for (const auto& b : ends) {
        if (a == b)
          continue;
        const Eigen::Vector3f& t = edges[b.first].ends[b.second].tangent;
        const float c = std::max (-1.0f, std::min (1.0f, from.tangent.dot (t)));
        Adjacency adj;
        adj.edge = b.first;
        adj.end = b.second;
        adj.angle = std::acos (c);
        from.adjacent.push_back (adj);
      }
    }
  }
}

namespace detail
{

///////////////////////////////////////////////////////////////////////////////////////////
void
groupRadiusAdjacency (const std::vector<Eigen::Vector3f>& positions, const std::vector<int>& groups, float radius,
                      std::vector<std::vector<int>>& neighbours)
{
  neighbours.assign (positions.size (), {});
  if (positions.empty () || !(radius > 0.0f))
    return;
  const Grid grid (positions, radius);
  const float r2 = radius * radius;
  for (std::size_t i = 0; i < positions.size (); ++i) {
    grid.forEachNear (positions[i], [&] (int j) {
      if (j != static_cast<int> (i) && groups[j] == groups[i] && (positions[j] - positions[i]).squaredNorm () <= r2)
        neighbours[i].push_back (j);
    });
    std::sort (neighbours[i].begin (), neighbours[i].end ());
  }
}

} // namespace detail
} // namespace pcl_subsym

// PCL_INSTANTIATE names the instantiation macro PCL_INSTANTIATE_<template>.
#define PCL_INSTANTIATE_buildCreaseSkeleton PCL_SUBSYM_INSTANTIATE_buildCreaseSkeleton
PCL_INSTANTIATE (buildCreaseSkeleton, PCL_SUBSYM_XYZ_POINT_TYPES)
