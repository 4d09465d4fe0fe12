/*
 * pcl_subsym_detect INPUT -o OUTDIR [--config F] [-v]
 *
 * The main job: find the subspace symmetries of a scan and write report.json,
 * labels.pcd and labels.ply (SPEC.md). The detection stages (graph matching, subspace
 * models, dense correspondences) are not built yet: this version runs the stages that
 * exist (loading, checking, normals, scale), says so, and writes the contract's files
 * with no groups, so that every consumer of the files can already be written against it.
 */
#include "tool_common.h"

#include <pcl_subsym/io/json.h>
#include <pcl_subsym/point_types.h>

#include <pcl/console/time.h>
#include <pcl/console/print.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include <iostream>
#include <limits>

using namespace pcl_subsym;

namespace
{

/** One row per input point, in input order: nothing is labelled yet. */
pcl::PointCloud<PointInstanceLabel>
makeLabels (const LoadedCloud& in, const std::string& path)
{
  // Rows of dropped (non-finite) points keep their NaN coordinates: re-read positions
  // through input_index so the order is the file's.
  const float nan = std::numeric_limits<float>::quiet_NaN ();
  pcl::PointCloud<PointInstanceLabel> labels;
  labels.resize (in.num_input_points);
  for (auto& p : labels) {
    p.x = p.y = p.z = nan;
    p.label = 0;
    p.group = -1;
    p.u = p.v = p.w = nan;
  }
  for (std::size_t i = 0; i < in.cloud->size (); ++i) {
    auto& p = labels[in.input_index[i]];
    p.x = (*in.cloud)[i].x;
    p.y = (*in.cloud)[i].y;
    p.z = (*in.cloud)[i].z;
  }
  labels.width = static_cast<std::uint32_t> (labels.size ());
  labels.height = 1;
  labels.is_dense = in.num_dropped == 0;
  (void) path;
  return labels;
}

void
saveLabelsPly (const pcl::PointCloud<PointInstanceLabel>& labels, const std::string& path)
{
  // Colour by instance; points in no instance are grey.
  pcl::PointCloud<pcl::PointXYZRGB> coloured;
  coloured.resize (labels.size ());
  for (std::size_t i = 0; i < labels.size (); ++i) {
    auto& q = coloured[i];
    q.x = labels[i].x;
    q.y = labels[i].y;
    q.z = labels[i].z;
    q.r = q.g = q.b = 160;
  }
  coloured.width = static_cast<std::uint32_t> (coloured.size ());
  coloured.height = 1;
  coloured.is_dense = labels.is_dense;
  if (pcl::io::savePLYFileBinary (path, coloured) < 0)
    throw std::runtime_error ("cannot write " + path);
}

} // namespace

int
main (int argc, char** argv)
{
  return tools::runTool ([&] {
    tools::ArgParser args ("pcl_subsym_detect", "INPUT -o OUTDIR [--config F] [-v]",
                           "Find subspace symmetries (repeated, non-rigidly varying parts) in a point cloud or mesh\n"
                           "(PCD, PLY or OBJ) and write OUTDIR/report.json, labels.pcd and labels.ply.\n"
                           "Status: loading, checking, normals and scale run; the detection stages are not built\n"
                           "yet, so every run reports no groups.");
    args.addOption ("-o,--output", "OUTDIR", "output directory (created if missing)");
    tools::addConfigOptions (args);
    args.addFlag ("-v,--verbose", "progress per stage with counts and times");
    args.setPositionals ("INPUT", 0, 1);
    if (!args.parse (argc, argv))
      return 0;
    bool print_only = false;
    const Parameters params = tools::readParameters (args, print_only);
    if (print_only)
      return 0;
    if (args.positionals ().empty ())
      throw tools::UsageError ("missing INPUT (usage: pcl_subsym_detect INPUT -o OUTDIR)");
    if (!args.has ("output"))
      throw tools::UsageError ("missing -o OUTDIR");
    const std::string input = args.positionals ()[0];
    const std::string outdir = args.get ("output");
    const bool verbose = args.has ("verbose");

    pcl::console::TicToc total, stage;
    total.tic ();
    json::Value timings = json::Value::object ();

    stage.tic ();
    const LoadedCloud in = tools::loadInput (input, params, verbose);
    timings["load"] = stage.toc () / 1000.0;

    const auto labels = makeLabels (in, input);

    tools::OutputFiles out;
    out.makeDirectory (outdir);
    json::Value report = json::Value::object ();
    report["input"] = input;
    report["num_points"] = in.num_input_points;
    report["parameters"] = params.toJson ();
    report["groups"] = json::Value::array ();
    report["status"] = "detection stages not built yet: loading, checking, normals and scale only";
    timings["total"] = total.toc () / 1000.0;
    report["timings_s"] = timings;

    stage.tic ();
    tools::writeTextFile (out.path (outdir + "/report.json"), report.dump () + "\n");
    if (pcl::io::savePCDFileBinary (out.path (outdir + "/labels.pcd"), labels) < 0)
      throw std::runtime_error ("cannot write labels.pcd");
    saveLabelsPly (labels, out.path (outdir + "/labels.ply"));
    out.commit ();

    std::cout << "pcl_subsym_detect: " << input << ": " << in.num_input_points << " points";
    if (in.num_dropped)
      std::cout << " (" << in.num_dropped << " non-finite dropped)";
    std::cout << ", diagonal " << in.scale.diagonal << ", spacing " << in.scale.spacing << "\n"
              << "no symmetry groups found (the detection stages are not built yet)\n"
              << "wrote " << outdir << "/report.json, labels.pcd, labels.ply in " << timings["total"].asNumber ()
              << " s" << std::endl;
    return 0;
  });
}
