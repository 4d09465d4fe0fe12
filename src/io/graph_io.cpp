/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * graph.json, graph.ply and creases.pcd rows of a FeatureGraph.
 */
#include <pcl_subsym/io/graph_io.h>
#include <pcl_subsym/io/output_files.h>
#include <pcl_subsym/point_types.h>

#include <pcl/point_cloud.h>

#include <nlohmann/json.hpp>

#include <charconv>
#include <cmath>
#include <cstdint>
#include <iomanip>
#include <limits>
#include <locale>
#include <sstream>

namespace pcl_subsym
{

using nlohmann::ordered_json;

///////////////////////////////////////////////////////////////////////////////////////////
void
graphToCreaseCloud (const FeatureGraph& graph, pcl::PointCloud<CreasePoint>& cloud)
{
  cloud.clear ();
  for (const auto& node : graph.nodes) {
    CreasePoint p;
    p.getVector3fMap () = node.position;
    p.kind = node.edges.empty () ? 0 : graph.edges[node.edges.front ()].kind;
    p.edge = -1;
    cloud.push_back (p);
  }
  for (std::size_t e = 0; e < graph.edges.size (); ++e) {
    const auto& edge = graph.edges[e];
    for (std::size_t k = 1; k + 1 < edge.polyline.size (); ++k) {
      CreasePoint p;
      p.getVector3fMap () = edge.polyline[k];
      p.kind = edge.kind;
      p.edge = static_cast<std::int32_t> (e);
      cloud.push_back (p);
    }
  }
  cloud.width = static_cast<std::uint32_t> (cloud.size ());
  cloud.height = 1;
  cloud.is_dense = true;
}

///////////////////////////////////////////////////////////////////////////////////////////
namespace
{

/** \brief The double with the fewest significant digits that reads back as f (so the
  * JSON says 0.1, not 0.100000001490116); locale independent (std::to_chars). */
ordered_json
shortFloat (float f)
{
  if (!std::isfinite (f))
    return (ordered_json (static_cast<double> (f)));
  char buffer[64];
  const auto written = std::to_chars (buffer, buffer + sizeof (buffer), f);
  double d = static_cast<double> (f);
  std::from_chars (buffer, written.ptr, d);
  return (ordered_json (d));
}

} // namespace

ordered_json
graphToJson (const FeatureGraph& graph)
{
  auto point = [] (const Eigen::Vector3f& p) {
    ordered_json v = ordered_json::array ();
    for (int k = 0; k < 3; ++k)
      v.push_back (shortFloat (p[k]));
    return (v);
  };
  ordered_json root = ordered_json::object ();
  ordered_json nodes = ordered_json::array ();
  for (std::size_t v = 0; v < graph.nodes.size (); ++v) {
    ordered_json node = ordered_json::object ();
    node["id"] = static_cast<long long> (v);
    node["position"] = point (graph.nodes[v].position);
    node["degree"] = graph.nodes[v].degree;
    nodes.push_back (std::move (node));
  }
  ordered_json edges = ordered_json::array ();
  for (std::size_t e = 0; e < graph.edges.size (); ++e) {
    const auto& edge = graph.edges[e];
    ordered_json out = ordered_json::object ();
    out["id"] = static_cast<long long> (e);
    out["source"] = edge.source;
    out["target"] = edge.target;
    out["kind"] = edge.kind;
    out["length"] = shortFloat (edge.length);
    out["curvature"] = shortFloat (edge.curvature);
    ordered_json polyline = ordered_json::array ();
    for (const auto& p : edge.polyline)
      polyline.push_back (point (p));
    out["polyline"] = std::move (polyline);
    edges.push_back (std::move (out));
  }
  root["nodes"] = std::move (nodes);
  root["edges"] = std::move (edges);
  return (root);
}

///////////////////////////////////////////////////////////////////////////////////////////
FeatureGraph
graphFromJson (const ordered_json& value, float tangent_length)
{
  auto vec3 = [] (const ordered_json& v, const std::string& what) {
    if (!v.is_array () || v.size () != 3)
      throw json::Error (what + ": expected an array of 3 numbers");
    return Eigen::Vector3f (static_cast<float> (json::asNumber (v[0])), static_cast<float> (json::asNumber (v[1])),
                            static_cast<float> (json::asNumber (v[2])));
  };
  FeatureGraph graph;
  const ordered_json& nodes = json::at (value, "nodes");
  const ordered_json& edges = json::at (value, "edges");
  if (!nodes.is_array () || !edges.is_array ())
    throw json::Error ("graph: \"nodes\" and \"edges\" must be arrays");
  for (std::size_t v = 0; v < nodes.size (); ++v) {
    const ordered_json& n = nodes[v];
    const long long id = json::asInt (json::at (n, "id"));
    if (id != static_cast<long long> (v))
      throw json::Error ("graph: node " + std::to_string (v) + " has id " + std::to_string (id));
    FeatureGraph::Node node;
    node.position = vec3 (json::at (n, "position"), "node " + std::to_string (v) + " position");
    graph.nodes.push_back (node);
  }
  std::vector<float> lengths, curvatures;
  double segment_sum = 0.0;
  std::size_t segments = 0;
  for (std::size_t e = 0; e < edges.size (); ++e) {
    const ordered_json& j = edges[e];
    const std::string name = "edge " + std::to_string (e);
    const long long id = json::asInt (json::at (j, "id"));
    if (id != static_cast<long long> (e))
      throw json::Error ("graph: " + name + " has id " + std::to_string (id));
    FeatureGraph::Edge edge;
    const long long source = json::asInt (json::at (j, "source")), target = json::asInt (json::at (j, "target"));
    if (source < 0 || target < 0 || source >= static_cast<long long> (graph.nodes.size ()) ||
        target >= static_cast<long long> (graph.nodes.size ()))
      throw json::Error ("graph: " + name + " refers to a missing node");
    edge.source = static_cast<int> (source);
    edge.target = static_cast<int> (target);
    lengths.push_back (static_cast<float> (json::asNumber (json::at (j, "length"))));
    curvatures.push_back (static_cast<float> (json::asNumber (json::at (j, "curvature"))));
    edge.curvature = curvatures.back ();
    if (const ordered_json* kind = json::find (j, "kind")) {
      const long long k = json::asInt (*kind);
      edge.kind = k > 0 ? 1 : (k < 0 ? -1 : 0);
    }
    else
      edge.kind = edge.curvature >= 0.0f ? 1 : -1;
    const ordered_json& polyline = json::at (j, "polyline");
    if (!polyline.is_array ())
      throw json::Error ("graph: " + name + " polyline must be an array");
    for (std::size_t k = 0; k < polyline.size (); ++k)
      edge.polyline.push_back (vec3 (polyline[k], name + " polyline point"));
    if (edge.polyline.size () < 2) {
      edge.polyline.clear ();
      edge.polyline.push_back (graph.nodes[edge.source].position);
      edge.polyline.push_back (graph.nodes[edge.target].position);
    }
    for (std::size_t k = 1; k < edge.polyline.size (); ++k) {
      segment_sum += (edge.polyline[k] - edge.polyline[k - 1]).norm ();
      ++segments;
    }
    edge.indices.assign (edge.polyline.size (), -1);
    graph.edges.push_back (std::move (edge));
  }
  if (!(tangent_length > 0.0f))
    tangent_length = segments ? 4.0f * static_cast<float> (segment_sum / static_cast<double> (segments)) : 1.0f;
  graph.updateAttributes (tangent_length);
  for (std::size_t e = 0; e < graph.edges.size (); ++e)
    graph.edges[e].length = lengths[e];
  return (graph);
}

namespace
{

/** A graph file on its own is a transaction of one: written whole or not at all. */
void
writeTextFile (const std::string& path, const std::string& text)
{
  OutputFiles out;
  out.writeText (path, text);
  out.commit ();
}

} // namespace

///////////////////////////////////////////////////////////////////////////////////////////
void
saveGraphJson (const std::string& path, const FeatureGraph& graph)
{
  writeTextFile (path, json::dump (graphToJson (graph), 2) + "\n");
}

///////////////////////////////////////////////////////////////////////////////////////////
std::string
graphToPly (const FeatureGraph& graph)
{
  std::size_t vertices = graph.nodes.size (), segments = 0;
  for (const auto& edge : graph.edges) {
    const std::size_t n = edge.polyline.size ();
    vertices += n >= 2 ? n - 2 : 0;
    segments += n >= 2 ? n - 1 : 0;
  }
  std::ostringstream out;
  out.imbue (std::locale::classic ());
  out << "ply\n"
      << "format ascii 1.0\n"
      << "comment pcl_subsym feature graph: " << graph.nodes.size () << " nodes, " << graph.edges.size ()
      << " edges; nodes white, ridges red, valleys blue, borders green\n"
      << "element vertex " << vertices << "\n"
      << "property float x\nproperty float y\nproperty float z\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      << "element edge " << segments << "\n"
      << "property int vertex1\nproperty int vertex2\n"
      << "end_header\n";
  out << std::setprecision (std::numeric_limits<float>::max_digits10);
  for (const auto& node : graph.nodes)
    out << node.position[0] << " " << node.position[1] << " " << node.position[2] << " 255 255 255\n";
  for (const auto& edge : graph.edges) {
    const char* colour = edge.kind > 0 ? " 255 0 0\n" : (edge.kind < 0 ? " 0 0 255\n" : " 0 160 0\n");
    for (std::size_t k = 1; k + 1 < edge.polyline.size (); ++k)
      out << edge.polyline[k][0] << " " << edge.polyline[k][1] << " " << edge.polyline[k][2] << colour;
  }
  std::size_t next = graph.nodes.size ();
  for (const auto& edge : graph.edges) {
    const std::size_t n = edge.polyline.size ();
    if (n < 2)
      continue;
    std::size_t prev = static_cast<std::size_t> (edge.source);
    for (std::size_t k = 1; k + 1 < n; ++k) {
      out << prev << " " << next << "\n";
      prev = next++;
    }
    out << prev << " " << edge.target << "\n";
  }
  return (out.str ());
}

///////////////////////////////////////////////////////////////////////////////////////////
void
saveGraphPly (const std::string& path, const FeatureGraph& graph)
{
  writeTextFile (path, graphToPly (graph));
}
} // namespace pcl_subsym
