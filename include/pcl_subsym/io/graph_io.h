/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The feature graph's files: `graph.json` (nodes and edges with their attributes, read
 * back by graphFromJson), `graph.ply` (for viewers) and the rows of `creases.pcd`.
 */
#pragma once

#include <pcl_subsym/features/feature_graph.h>
#include <pcl_subsym/io/json_util.h>

#include <nlohmann/json_fwd.hpp>

#include <string>

namespace pcl_subsym
{

/** \brief The rows of `creases.pcd`: every graph point with its kind and its edge id
  * (-1 at nodes). Nodes come first (in node order, kind of their first edge), then each
  * edge's interior polyline points in order. */
void
graphToCreaseCloud (const FeatureGraph& graph, pcl::PointCloud<CreasePoint>& cloud);

/** \brief `graph.json`: { "nodes": [ { "id", "position", "degree" } ],
  * "edges": [ { "id", "source", "target", "kind", "length", "curvature", "polyline" } ] }.
  * ("kind", +1 ridge / -1 valley / 0 border, is an addition to the file contract's fields.)
  * Ids, degrees, sources, targets and kinds are integers; positions, lengths and
  * curvatures the shortest doubles that read back as the same floats. */
nlohmann::ordered_json
graphToJson (const FeatureGraph& graph);

/** \brief Inverse of graphToJson: nodes, edges, kinds and polylines are read, the rest
  * is recomputed with FeatureGraph::updateAttributes(tangent_length) (tangent_length <= 0:
  * 4 x the mean polyline segment, about FeatureGraphExtraction's default; pass
  * getUsedTangentLength () to reproduce the extracted graph exactly); stored lengths and
  * curvatures are kept. Throws json::Error on malformed documents (missing members,
  * ids out of order or out of range). point indices are -1. */
FeatureGraph
graphFromJson (const nlohmann::ordered_json& value, float tangent_length = 0.0f);

/** \brief Write graphToJson(graph) to path, whole or not at all (OutputFiles: a temporary
  * beside it, flushed, renamed at the end).
  * \throws OutputError("PATH: problem") when the file cannot be written */
void
saveGraphJson (const std::string& path, const FeatureGraph& graph);

/** \brief ASCII PLY of the graph for viewers (MeshLab, CloudCompare): element vertex
  * (x y z, red green blue: nodes white, ridge points red, valley points blue, border
  * points green) with the
  * nodes first and then every edge's interior polyline points, and element edge
  * (vertex1 vertex2) with one segment per polyline step. */
std::string
graphToPly (const FeatureGraph& graph);

/** \brief Write graphToPly(graph) to path, as saveGraphJson does.
  * \throws OutputError("PATH: problem") when the file cannot be written */
void
saveGraphPly (const std::string& path, const FeatureGraph& graph);

} // namespace pcl_subsym
