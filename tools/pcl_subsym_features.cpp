/*
 * pcl_subsym_features INPUT -o OUTDIR [--config F] [-v]
 *
 * Stages 2–4 alone (signed curvature, crease lines, feature graph), for inspection and
 * for PCL users who want only the crease graph. Writes curvature.pcd, creases.pcd,
 * graph.json and graph.ply. graph.json is written last: present, it marks a
 * complete result (OutputFiles).
 */
#include "tool_common.h"

#include <pcl_subsym/io/graph_io.h>
#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/pipeline/pipeline.h>

#include <pcl/console/time.h>
#include <pcl/io/pcd_io.h>

#include <nlohmann/json.hpp>

#include <iostream>
#include <limits>

using namespace pcl_subsym;

namespace
{

/** One row per input point, in input order; rows of dropped points are NaN. */
pcl::PointCloud<PointSignedCurvature>
curvatureRows (const LoadedCloud& in, const pcl::PointCloud<SignedCurvature>& curvature)
{
  const float nan = std::numeric_limits<float>::quiet_NaN ();
  pcl::PointCloud<PointSignedCurvature> rows;
  rows.resize (in.num_input_points);
  for (auto& p : rows)
    p.x = p.y = p.z = p.kmax = p.kmin = p.dx = p.dy = p.dz = nan;
  bool dense = in.num_dropped == 0;
  for (std::size_t i = 0; i < in.cloud->size (); ++i) {
    auto& p = rows[in.input_index[i]];
    p.getVector3fMap () = ((*in.cloud)[i].getVector3fMap ().cast<double> () + in.offset).cast<float> ();
    const auto& c = curvature[i];
    p.kmax = c.kmax;
    p.kmin = c.kmin;
    p.dx = c.dx;
    p.dy = c.dy;
    p.dz = c.dz;
    dense = dense && std::isfinite (c.kmax);
  }
  rows.width = static_cast<std::uint32_t> (rows.size ());
  rows.height = 1;
  rows.is_dense = dense;
  return rows;
}

} // namespace

int
main (int argc, char** argv)
{
  return tools::runTool ([&] {
    tools::ArgParser args (
        "pcl_subsym_features", "INPUT -o OUTDIR [--config F] [-v]",
        "Signed principal curvature, crease lines and the feature graph of a point cloud or mesh\n"
        "(PCD, PLY or OBJ), paper section 4.1. Writes OUTDIR/curvature.pcd (x y z kmax kmin dx dy dz,\n"
        "one row per input point), creases.pcd (x y z kind edge), graph.json and graph.ply.");
    tools::RunLine run;
    if (!tools::parseStandardRun (args, argc, argv, run))
      return 0;
    const Parameters& params = run.params;
    const std::string& input = run.input;
    const std::string& outdir = run.output;
    const bool verbose = run.verbose;
    // Lock OUTDIR and create the temporaries before the work; graph.json, written last,
    // marks a complete result (OutputFiles).
    OutputFiles out;
    out.makeDirectory (outdir);
    for (const char* name : {"/curvature.pcd", "/creases.pcd", "/graph.ply"})
      out.path (outdir + name);
    out.path (outdir + "/graph.json", true);

    pcl::console::TicToc total;
    total.tic ();
    const LoadedCloud in = tools::loadInput (input, params, verbose);
    Pipeline pipeline (params);
    if (verbose)
      pipeline.setProgress (
          [] (const std::string& stage, const std::string& msg) { std::cerr << stage << ": " << msg << std::endl; });
    const Features features = pipeline.computeFeatures (in);

    // The outputs are in the file's frame: add back the recentring offset of
    // georeferenced coordinates (zero otherwise).
    FeatureGraph graph = features.graph;
    if (!in.offset.isZero ()) {
      auto shift = [&in] (Eigen::Vector3f& x) { x = (x.cast<double> () + in.offset).cast<float> (); };
      for (auto& n : graph.nodes)
        shift (n.position);
      for (auto& e : graph.edges)
        for (auto& x : e.polyline)
          shift (x);
    }
    pcl::PointCloud<CreasePoint> creases;
    graphToCreaseCloud (graph, creases);

    const pcl::PointCloud<PointSignedCurvature> rows = curvatureRows (in, *features.curvature);
    out.write (
        outdir + "/curvature.pcd",
        [&rows] (const std::string& tmp) { return pcl::io::savePCDFileBinary (tmp, rows) >= 0; },
        rows.size () * sizeof (PointSignedCurvature) + 4096);
    out.write (
        outdir + "/creases.pcd",
        [&creases] (const std::string& tmp) {
          // PCL refuses to write an empty binary PCD; an empty ASCII one is valid.
          return (creases.empty () ? pcl::io::savePCDFileASCII (tmp, creases)
                                   : pcl::io::savePCDFileBinary (tmp, creases)) >= 0;
        },
        creases.size () * sizeof (CreasePoint) + 4096);
    out.writeText (outdir + "/graph.ply", graphToPly (graph));
    out.writeText (outdir + "/graph.json", json::dump (graphToJson (graph)) + "\n");
    out.commit ();

    std::size_t ridges = 0;
    for (const auto& e : features.graph.edges)
      ridges += e.kind > 0;
    std::cout << "pcl_subsym_features: " << input << ": " << in.cloud->size () << " points, " << features.lines.size ()
              << " crease lines (|kmax| >= " << features.crease_threshold << "), graph " << features.graph.nodes.size ()
              << " nodes, " << features.graph.edges.size () << " edges (" << ridges << " ridges, "
              << features.graph.edges.size () - ridges << " valleys)\n"
              << "wrote " << outdir << "/curvature.pcd, creases.pcd, graph.json, graph.ply in " << total.toc () / 1000.0
              << " s" << std::endl;
    return 0;
  });
}
