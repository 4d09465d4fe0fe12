/*
 * pcl_subsym_synth --scene NAME -o OUT.pcd --truth PREFIX [--points N] [--noise F]
 *                  [--hole F] [--seed S] [--hole-instance ID]
 *                  [--sampling random|grid|scanline] [--list] [-v]
 *
 * Synthetic scenes with ground truth: OUT.pcd holds the (noisy) points with
 * exact normals (PointNormal, binary), PREFIX.pcd one truth row per output point in the
 * same order (x y z clean position, instance, tu tv tw), PREFIX.json the scene, its
 * options and its instances, and, with --hole, PREFIX_hole.pcd the removed points.
 * Scenes: facade, keyboard, mullions, ornaments, street; samplings: random (default), grid,
 * scanline (see include/pcl_subsym/synth/scenes.h). Same options, same bytes.
 */
#include "tool_common.h"

#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/synth/scenes.h>

#include <pcl/console/print.h>
#include <pcl/console/time.h>
#include <pcl/io/pcd_io.h>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <iostream>
#include <stdexcept>

using namespace pcl_subsym;

namespace
{

synth::SceneOptions
readOptions (const tools::ArgParser& args)
{
  synth::SceneOptions o;
  if (!args.has ("scene"))
    throw tools::UsageError ("missing --scene NAME (see pcl_subsym_synth --list)");
  o.scene = args.get ("scene");
  o.num_points = args.getInt ("points", o.num_points);
  o.noise = args.getDouble ("noise", o.noise);
  o.hole = args.getDouble ("hole", o.hole);
  if (args.has ("sampling"))
    o.sampling = args.get ("sampling");
  const long long seed = args.getInt ("seed", 1);
  if (seed < 0)
    throw tools::UsageError ("--seed must be in [0, 2^53] (got " + std::to_string (seed) + ")");
  o.seed = static_cast<std::uint64_t> (seed);
  const long long hole_instance = args.getInt ("hole-instance", 0);
  if (args.has ("hole-instance") && hole_instance <= 0)
    throw tools::UsageError ("--hole-instance must be a positive instance id (got " + std::to_string (hole_instance) +
                             ")");
  if (hole_instance > 1000000)
    throw tools::UsageError ("--hole-instance " + std::to_string (hole_instance) + " is out of range");
  o.hole_instance = static_cast<int> (hole_instance);
  if (o.hole_instance > 0 && o.hole == 0.0)
    throw tools::UsageError ("--hole-instance needs --hole F > 0");
  const std::string problem = o.check ();
  if (!problem.empty ())
    throw tools::UsageError (problem);
  return o;
}

bool
sameFile (const std::string& a, const std::string& b)
{
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path pa = fs::weakly_canonical (a, ec);
  const fs::path pb = fs::weakly_canonical (b, ec);
  return pa == pb;
}

template <typename PointT>
void
savePcd (OutputFiles& out, const std::string& final_path, const pcl::PointCloud<PointT>& cloud)
{
  out.write (
      final_path,
      [&cloud] (const std::string& tmp) {
        pcl::PCDWriter writer;
        return writer.writeBinary (tmp, cloud) >= 0;
      },
      cloud.size () * sizeof (PointT) + 4096);
}

} // namespace

int
main (int argc, char** argv)
{
  return tools::runTool ([&] {
    tools::ArgParser args (
        "pcl_subsym_synth",
        "--scene NAME -o OUT.pcd --truth PREFIX [--points N] [--noise F] [--hole F] [--seed S] [--sampling KIND]",
        "Generate a synthetic scene whose repeated parts vary non-rigidly in a known 2D shape space, with\n"
        "ground truth. Writes OUT.pcd (x y z normal_x normal_y normal_z curvature, binary; exact normals,\n"
        "noisy positions), PREFIX.pcd (one row per OUT point, same order: clean x y z, instance (0 =\n"
        "background), template coordinates tu tv tw), PREFIX.json (scene, options, bounding box, per\n"
        "instance id, latent parameters, diagonal, placement) and with --hole PREFIX_hole.pcd (the removed\n"
        "points). Same options, same bytes. Scenes: facade, keyboard, mullions, ornaments and street (12\n"
        "facades side by side, 180 windows, for tiling; see --list).\n"
        "Samplings: random (N i.i.d. points uniform by area), grid (a half-jittered grid per surface piece,\n"
        "in proportion to area) and scanline (a terrestrial laser station in front of the scene: a regular\n"
        "azimuth x elevation grid of rays, each keeping the first surface it hits, so density falls with\n"
        "range and shadowed parts are missing; exactly N of the hits are kept; the station is in\n"
        "PREFIX.json \"scanner\").");
    args.addOption ("--scene", "NAME", "scene to generate: facade, keyboard, mullions, ornaments or street");
    args.addOption ("-o,--output", "OUT.pcd", "output cloud (.pcd)");
    args.addOption ("--truth", "PREFIX", "ground-truth prefix: writes PREFIX.json, PREFIX.pcd [, PREFIX_hole.pcd]");
    args.addOption ("--points", "N", "number of surface samples before the hole", "100000");
    args.addOption ("--noise", "F",
                    "Gaussian noise std dev per coordinate, fraction of the longest bounding-box side "
                    "(paper: 0.002, 0.005)",
                    "0");
    args.addOption ("--hole", "F", "remove a contiguous fraction F in [0, 1) of one instance's points", "0");
    args.addOption ("--hole-instance", "ID", "instance that gets the hole", "chosen from the seed");
    args.addOption ("--sampling", "KIND",
                    "random (i.i.d. uniform by area), grid (half-jittered grid per piece) or scanline "
                    "(a terrestrial laser station: rows of constant elevation, columns of constant azimuth, "
                    "first hits only, density falling with range, shadows)",
                    "random");
    args.addOption ("--seed", "S", "random seed (latent parameters, sampling, noise, hole)", "1");
    args.addFlag ("--list", "list the scenes and the samplings and exit");
    args.addFlag ("-v,--verbose", "print the instances and timings");
    if (!args.parse (argc, argv))
      return 0;
    if (args.has ("list")) {
      for (const auto& name : synth::sceneNames ())
        std::cout << name << "  " << synth::sceneInstanceCount (name)
                  << " instances: " << synth::sceneDescription (name) << "\n";
      std::cout << "samplings:";
      for (const auto& name : synth::samplingNames ())
        std::cout << " " << name;
      std::cout << " (default random)\n";
      return 0;
    }
    if (args.has ("verbose"))
      pcl::console::setVerbosityLevel (pcl::console::L_INFO);

    const synth::SceneOptions options = readOptions (args);
    if (!args.has ("output"))
      throw tools::UsageError ("missing -o OUT.pcd");
    if (!args.has ("truth"))
      throw tools::UsageError ("missing --truth PREFIX");
    const std::string out_path = args.get ("output");
    const std::string prefix = args.get ("truth");
    if (std::filesystem::path (out_path).extension () != ".pcd")
      throw tools::UsageError (out_path + ": the output cloud must be a .pcd file");
    if (prefix.empty ())
      throw tools::UsageError ("--truth PREFIX must not be empty");
    const std::string truth_pcd = prefix + ".pcd", truth_json = prefix + ".json", hole_pcd = prefix + "_hole.pcd";
    for (const auto& f : {truth_pcd, truth_json, hole_pcd})
      if (sameFile (out_path, f))
        throw tools::UsageError (out_path + ": -o and --truth " + prefix + " name the same file");

    // Register the outputs first: a missing output directory fails before any work.
    OutputFiles out;
    out.path (out_path);
    out.path (truth_pcd);
    out.path (truth_json);
    const bool with_hole = options.hole > 0.0;
    if (with_hole)
      out.path (hole_pcd);

    pcl::console::TicToc timer;
    timer.tic ();
    const synth::Scene scene = synth::generateScene (options);
    const double t_generate = timer.toc () / 1000.0;

    savePcd (out, out_path, scene.cloud);
    savePcd (out, truth_pcd, scene.truth);
    if (with_hole)
      savePcd (out, hole_pcd, scene.hole);
    out.writeText (truth_json, json::dump (scene.toJson ()) + "\n");
    out.commit ();

    if (args.has ("verbose"))
      for (const auto& inst : scene.instances) {
        pcl::console::print_info ("  %s %d: latent [", inst.class_name.c_str (), inst.id);
        for (std::size_t i = 0; i < inst.latent.size (); ++i)
          pcl::console::print_value ("%s%g", i ? ", " : "", inst.latent[i]);
        pcl::console::print_info ("], %zu points", inst.num_points);
        if (inst.num_hole_points)
          pcl::console::print_info (" (+ %zu in the hole)", inst.num_hole_points);
        pcl::console::print_info ("\n");
      }
    std::cout << "pcl_subsym_synth: " << options.scene << ", seed " << options.seed << ": " << scene.cloud.size ()
              << " points, " << scene.instances.size () << " instances, " << scene.num_background_points
              << " background points";
    std::cout << ", " << options.sampling << " sampling";
    if (options.sampling == "scanline")
      std::cout << " (" << scene.scanner.num_hits << " hits of " << scene.scanner.columns * scene.scanner.rows
                << " rays, step " << scene.scanner.step << " rad)";
    if (options.noise > 0.0)
      std::cout << ", noise sigma " << scene.noise_sigma;
    if (scene.hole_instance > 0)
      std::cout << ", hole of " << scene.hole.size () << " points in instance " << scene.hole_instance;
    std::cout << "\nwrote " << out_path << ", " << truth_pcd << ", " << truth_json << (with_hole ? ", " + hole_pcd : "")
              << " (generated in " << t_generate << " s)" << std::endl;
    return 0;
  });
}
