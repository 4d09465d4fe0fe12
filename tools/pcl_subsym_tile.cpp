/*
 * pcl_subsym_tile INPUT -o TILEDIR [--tile-size L] [--overlap L] [--tile-points N]
 *                 [--plane auto|xy|xz|yz] [-v]
 *
 * Cut a scan too large for one detection into overlapping tiles on a square grid in a
 * plane (the ground plane of a city scan), streaming the input so that a file larger
 * than memory can be tiled: three passes over the file (bounds; counts per tile; the
 * records), each holding only a few MiB of it. Every tile is a file of the input's
 * format holding the input's own records (every field kept), with a rows file giving
 * each tile point's row in the input; TILEDIR/manifest.json lists the tiles and is
 * written last. scripts/run_tiles.py runs pcl_subsym_detect on every tile (on this
 * machine or a cluster), pcl_subsym_merge joins the results.
 *
 * Overlap: tile (i, j) holds the points of its core cell grown by overlap/2 on every
 * side, so two neighbours share a band `overlap` wide and a part no larger than the
 * overlap lies whole in the tile whose core holds its centre (the merge keeps each
 * instance from that tile only).
 */
#include "tool_common.h"

#include <pcl_subsym/io/input_error.h>
#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/io/output_files.h>
#include <pcl_subsym/io/point_stream.h>

#include <pcl/console/time.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <sstream>

#include <unistd.h>

using namespace pcl_subsym;
namespace fs = std::filesystem;

namespace
{

/** The overlap, when not given, as a fraction of the tile size: a repeated part up to a
  * quarter of a tile across is whole in one tile. A detection needs at least three
  * whole instances in a tile to see a group, so parts much larger than that could not
  * be found in a tile anyway. */
constexpr double kOverlapFraction = 0.25;
/** Default points per tile (core cell, on average over the occupied cells): about
  * 0.3 GiB and 10 s of pcl_subsym_detect on two cores. */
constexpr long long kDefaultTilePoints = 1000000;
/** Cells along the longer side of the occupancy grid that estimates the occupied area. */
constexpr int kOccupancyCells = 1024;
/** More tiles than this is a mistake of units (a tile size in millimetres on a file in metres). */
constexpr long long kMaxTiles = 100000;

struct Tile
{
  int i = 0, j = 0;
  std::string name;
  RecordStats stats;
  std::uint64_t core = 0;
  double core_min[2] = {0, 0}, core_max[2] = {0, 0};
};

/** Buffered appends to many files: every file gets a buffer, written out (open, append,
  * close) when it is full, so the number of files is not bounded by open descriptors. */
class AppendBuffers
{
public:
  AppendBuffers (std::vector<std::string> paths, std::size_t buffer_bytes)
    : paths_ (std::move (paths)), buffers_ (paths_.size ()), limit_ (buffer_bytes)
  {}
  void
  append (std::size_t k, const char* data, std::size_t n)
  {
    buffers_[k].append (data, n);
    if (buffers_[k].size () >= limit_)
      flush (k);
  }
  void
  flush (std::size_t k)
  {
    if (buffers_[k].empty ())
      return;
    appendToFile (paths_[k], buffers_[k].data (), buffers_[k].size ());
    buffers_[k].clear ();
    buffers_[k].shrink_to_fit ();
  }
  void
  flushAll ()
  {
    for (std::size_t k = 0; k < buffers_.size (); ++k)
      flush (k);
  }

private:
  std::vector<std::string> paths_;
  std::vector<std::string> buffers_;
  std::size_t limit_;
};

/** Removes the staging directory unless released. */
struct StagingDirectory
{
  std::string path;
  ~StagingDirectory ()
  {
    if (!path.empty ()) {
      std::error_code ec;
      fs::remove_all (path, ec);
    }
  }
};

std::string
tileName (int i, int j)
{
  std::ostringstream s;
  s << "tile_" << std::setw (4) << std::setfill ('0') << i << '_' << std::setw (4) << std::setfill ('0') << j;
  return s.str ();
}

nlohmann::ordered_json
vec (const Eigen::Vector3d& v)
{
  return nlohmann::ordered_json (std::vector<double>{v.x (), v.y (), v.z ()});
}

} // namespace

int
main (int argc, char** argv)
{
  return tools::runTool ([&] {
    tools::ArgParser args (
        "pcl_subsym_tile", "INPUT -o TILEDIR [--tile-size L] [--overlap L] [--tile-points N] [--plane P] [-v]",
        "Cut a large scan (PCD ascii/binary, PLY with vertices first, LAS, XYZ text) into overlapping tiles on\n"
        "a square grid in a plane, streaming the file (its size is not bounded by the memory). Each tile is a\n"
        "file of the input's format with the input's records (every field kept) and a .rows file of their\n"
        "input rows (little-endian uint64); TILEDIR/manifest.json lists them and is written last. Then run\n"
        "scripts/run_tiles.py TILEDIR (pcl_subsym_detect on every tile, locally or on a Dask cluster) and\n"
        "pcl_subsym_merge TILEDIR -o OUTDIR. TILEDIR must not exist or be empty.");
    args.addOption ("-o,--output", "TILEDIR", "output directory (created)");
    args.addOption ("--tile-size", "L",
                    "side of a tile's core cell, in file units; default: the size that puts --tile-points points "
                    "in a cell on average over the occupied area");
    args.addOption ("--overlap", "L",
                    "width of the band two neighbouring tiles share (each tile is its cell grown by L/2 on every "
                    "side; a part up to L across is whole in one tile); less than the tile size",
                    "a quarter of the tile size");
    args.addOption ("--tile-points", "N", "points per tile when --tile-size is not given", "1000000");
    args.addOption ("--plane", "P",
                    "tiling plane: xy, xz, yz, or auto (the two axes along which the bounding box is longest: the "
                    "ground plane of a city scan, the wall of a facade)",
                    "auto");
    args.addFlag ("-v,--verbose", "progress on stderr");
    args.setPositionals ("INPUT", 1, 1);
    if (!args.parse (argc, argv))
      return 0;
    if (!args.has ("output"))
      throw tools::UsageError ("missing -o TILEDIR");
    const std::string input = args.positionals ()[0];
    const std::string tiledir = args.get ("output");
    const bool verbose = args.has ("verbose");
    const std::string plane_arg = args.get ("plane", "auto");
    if (plane_arg != "auto" && plane_arg != "xy" && plane_arg != "xz" && plane_arg != "yz")
      throw tools::UsageError ("--plane: expected auto, xy, xz or yz, got '" + plane_arg + "'");
    const long long tile_points = args.getInt ("tile-points", kDefaultTilePoints);
    if (tile_points < 1000)
      throw tools::UsageError ("--tile-points: at least 1000");
    double tile_size = args.getDouble ("tile-size", 0.0);
    if (args.has ("tile-size") && !(tile_size > 0.0 && std::isfinite (tile_size)))
      throw tools::UsageError ("--tile-size: a positive length");
    double overlap = args.getDouble ("overlap", -1.0);
    if (args.has ("overlap") && !(overlap >= 0.0 && std::isfinite (overlap)))
      throw tools::UsageError ("--overlap: a length of 0 or more");
    tools::checkInputFile (input);
    const std::string input_abs = fs::absolute (input).lexically_normal ().string ();
    pcl::console::TicToc total;
    total.tic ();

    // The output directory, before any work: locked, empty (but for what our own killed
    // runs left: their staging folders and manifest temporaries, removed here), tiles
    // staged in a hidden folder and moved beside the manifest at the end.
    OutputFiles out;
    out.makeDirectory (tiledir);
    const std::string manifest_path = tiledir + "/manifest.json";
    std::error_code ec;
    for (const auto& e : fs::directory_iterator (tiledir, ec))
      if (e.path ().filename ().string ().rfind (".pcl_subsym_staging.", 0) == 0)
        fs::remove_all (e.path (), ec);
    out.path (manifest_path, true);
    for (const auto& e : fs::directory_iterator (tiledir, ec)) {
      const std::string name = e.path ().filename ().string ();
      if (name.rfind (".pcl_subsym", 0) != 0 && name.rfind ("manifest.tmp.", 0) != 0)
        throw tools::UsageError (tiledir + ": not empty (an earlier tiling? remove it or choose another TILEDIR)");
    }
    StagingDirectory staging;
    staging.path = tiledir + "/.pcl_subsym_staging." + std::to_string (::getpid ());
    if (!fs::create_directories (staging.path, ec) || ec)
      throw tools::UsageError (staging.path + ": cannot create (" + ec.message () + ")");

    PointRecordStream stream (input);
    Eigen::Vector3d xyz;
    std::string_view record;

    // Pass 1: rows and bounds.
    RecordStats all;
    std::uint64_t finite = 0;
    while (stream.next (xyz, record)) {
      stream.accumulate (all, xyz, record);
      finite += xyz.allFinite ();
    }
    const std::uint64_t rows = stream.getRow ();
    if (finite == 0)
      throw InputError (input, rows == 0 ? "has no points" : "has no finite points");
    const Eigen::Vector3d extent = all.max - all.min;
    int ax[2] = {0, 1};
    if (plane_arg == "auto") {
      int order[3] = {0, 1, 2};
      std::stable_sort (order, order + 3, [&] (int a, int b) { return extent[a] > extent[b]; });
      ax[0] = std::min (order[0], order[1]);
      ax[1] = std::max (order[0], order[1]);
    }
    else {
      ax[0] = plane_arg[0] - 'x';
      ax[1] = plane_arg[1] - 'x';
    }
    const std::string plane = std::string (1, char ('x' + ax[0])) + char ('x' + ax[1]);
    const double ext0 = extent[ax[0]], ext1 = extent[ax[1]];
    if (verbose)
      std::cerr << "pass 1: " << rows << " rows (" << finite << " finite), " << stream.getFormat () << ", plane "
                << plane << ", extent " << ext0 << " x " << ext1 << " (" << total.toc () / 1000.0 << " s)\n";

    if (!args.has ("tile-size")) {
      // The occupied area of the plane, from a grid of square cells; then the cell side
      // that holds tile_points points on average.
      const double longer = std::max (ext0, ext1);
      const double cell = longer > 0.0 ? longer / kOccupancyCells : 1.0;
      const std::size_t n0 = static_cast<std::size_t> (ext0 / cell) + 1,
                        n1 = static_cast<std::size_t> (ext1 / cell) + 1;
      std::vector<std::uint8_t> occupied (n0 * n1, 0);
      stream.rewind ();
      while (stream.next (xyz, record))
        if (xyz.allFinite ()) {
          const std::size_t a = std::min (n0 - 1, static_cast<std::size_t> ((xyz[ax[0]] - all.min[ax[0]]) / cell));
          const std::size_t b = std::min (n1 - 1, static_cast<std::size_t> ((xyz[ax[1]] - all.min[ax[1]]) / cell));
          occupied[a * n1 + b] = 1;
        }
      const double area = static_cast<double> (std::count (occupied.begin (), occupied.end (), 1)) * cell * cell;
      tile_size = std::sqrt (area * static_cast<double> (tile_points) / static_cast<double> (finite));
      if (!(tile_size > 0.0))
        tile_size = std::max (longer, 1e-12);
    }
    if (!args.has ("overlap"))
      overlap = kOverlapFraction * tile_size;
    if (overlap >= tile_size)
      throw tools::UsageError ("--overlap " + std::to_string (overlap) + " is not less than the tile size " +
                               std::to_string (tile_size));
    if (!std::isfinite (ext0) || !std::isfinite (ext1))
      throw InputError (input, "the points' extent is not finite");
    // In double first: a tiny tile size would overflow the integer grid size.
    const double d0 = std::max (1.0, std::ceil (ext0 / tile_size)), d1 = std::max (1.0, std::ceil (ext1 / tile_size));
    if (!(d0 * d1 <= static_cast<double> (kMaxTiles)))
      throw tools::UsageError ("--tile-size " + std::to_string (tile_size) + " makes a grid of " + std::to_string (d0) +
                               " x " + std::to_string (d1) + " tiles (at most " + std::to_string (kMaxTiles) +
                               "); a larger tile size, or the file's units?");
    const long long g0 = static_cast<long long> (d0), g1 = static_cast<long long> (d1);
    const double o0 = all.min[ax[0]], o1 = all.min[ax[1]];
    const double half = 0.5 * overlap;

    // The tiles a point belongs to: its core cell and the neighbours whose grown cell
    // holds it (overlap < tile size, so only the 8 neighbours can).
    const auto cellOf = [&] (double v, double o, long long g) {
      return std::clamp (static_cast<long long> (std::floor ((v - o) / tile_size)), 0LL, g - 1);
    };
    std::vector<long long> member;
    const auto tilesOf = [&] (const Eigen::Vector3d& p, long long& core) {
      member.clear ();
      const double u = p[ax[0]], v = p[ax[1]];
      const long long ci = cellOf (u, o0, g0), cj = cellOf (v, o1, g1);
      core = ci * g1 + cj;
      for (long long i = std::max (0LL, ci - 1); i <= std::min (g0 - 1, ci + 1); ++i) {
        const double lo = o0 + i * tile_size - half, hi = o0 + (i + 1) * tile_size + half;
        if (i != ci && !(u >= lo && u < hi))
          continue;
        for (long long j = std::max (0LL, cj - 1); j <= std::min (g1 - 1, cj + 1); ++j) {
          const double lo1 = o1 + j * tile_size - half, hi1 = o1 + (j + 1) * tile_size + half;
          if (j != cj && !(v >= lo1 && v < hi1))
            continue;
          member.push_back (i * g1 + j);
        }
      }
    };

    // Pass 2: counts and header figures per tile.
    std::vector<Tile> grid (static_cast<std::size_t> (g0 * g1));
    for (long long i = 0; i < g0; ++i)
      for (long long j = 0; j < g1; ++j) {
        Tile& t = grid[i * g1 + j];
        t.i = static_cast<int> (i);
        t.j = static_cast<int> (j);
        t.name = tileName (t.i, t.j);
        t.core_min[0] = o0 + i * tile_size;
        t.core_max[0] = o0 + (i + 1) * tile_size;
        t.core_min[1] = o1 + j * tile_size;
        t.core_max[1] = o1 + (j + 1) * tile_size;
      }
    stream.rewind ();
    long long core = 0;
    while (stream.next (xyz, record)) {
      if (!xyz.allFinite ())
        continue;
      tilesOf (xyz, core);
      ++grid[core].core;
      for (long long k : member)
        stream.accumulate (grid[k].stats, xyz, record);
    }
    std::vector<std::size_t> used; // tiles with points, in cell order
    for (std::size_t k = 0; k < grid.size (); ++k)
      if (grid[k].stats.count > 0)
        used.push_back (k);
    if (verbose)
      std::cerr << "pass 2: grid " << g0 << " x " << g1 << " of " << tile_size << " (overlap " << overlap << "), "
                << used.size () << " tiles with points (" << total.toc () / 1000.0 << " s)\n";

    std::vector<std::string> paths;
    std::vector<long long> slot (grid.size (), -1);
    for (std::size_t u = 0; u < used.size (); ++u) {
      const Tile& t = grid[used[u]];
      slot[used[u]] = static_cast<long long> (u);
      paths.push_back (staging.path + "/" + t.name + stream.getExtension ());
      paths.push_back (staging.path + "/" + t.name + ".rows");
    }
    {
      // Headers first (their counts are known), then the records.
      for (std::size_t u = 0; u < used.size (); ++u) {
        const std::string h = stream.header (grid[used[u]].stats);
        appendToFile (paths[2 * u], h.data (), h.size ());
      }
      // 64 MiB of buffers in all (at least 16 KiB and at most 1 MiB a file): the memory
      // does not grow with the input.
      const std::size_t buffer =
          std::clamp<std::size_t> ((std::size_t (64) << 20) / std::max<std::size_t> (1, paths.size ()),
                                   std::size_t (16) << 10, std::size_t (1) << 20);
      AppendBuffers files (paths, buffer);
      stream.rewind ();
      std::uint64_t row = 0;
      while (stream.next (xyz, record)) {
        row = stream.getRow () - 1;
        if (!xyz.allFinite ())
          continue;
        tilesOf (xyz, core);
        const std::uint64_t le = row; // little-endian hosts only (x86-64, arm64)
        for (long long k : member) {
          const std::size_t u = static_cast<std::size_t> (slot[k]);
          files.append (2 * u, record.data (), record.size ());
          files.append (2 * u + 1, reinterpret_cast<const char*> (&le), sizeof le);
        }
      }
      files.flushAll ();
    }
    if (verbose)
      std::cerr << "pass 3: " << used.size () << " tiles written (" << total.toc () / 1000.0 << " s)\n";

    nlohmann::ordered_json manifest = nlohmann::ordered_json::object ();
    manifest["format"] = "pcl_subsym_tiles";
    manifest["version"] = 1;
    manifest["input"] = input_abs;
    manifest["input_format"] = stream.getFormat ();
    manifest["num_points"] = rows;
    manifest["num_finite_points"] = finite;
    manifest["plane"] = plane;
    manifest["axes"] = std::vector<int>{ax[0], ax[1]};
    manifest["tile_size"] = tile_size;
    manifest["overlap"] = overlap;
    manifest["origin"] = std::vector<double>{o0, o1};
    manifest["grid"] = std::vector<long long>{g0, g1};
    manifest["bounds_min"] = vec (all.min);
    manifest["bounds_max"] = vec (all.max);
    nlohmann::ordered_json tiles = nlohmann::ordered_json::array ();
    for (std::size_t u = 0; u < used.size (); ++u) {
      const Tile& t = grid[used[u]];
      nlohmann::ordered_json jt = nlohmann::ordered_json::object ();
      jt["name"] = t.name;
      jt["cell"] = std::vector<int>{t.i, t.j};
      jt["file"] = t.name + stream.getExtension ();
      jt["rows_file"] = t.name + ".rows";
      jt["num_points"] = t.stats.count;
      jt["num_core_points"] = t.core;
      jt["core_min"] = std::vector<double>{t.core_min[0], t.core_min[1]};
      jt["core_max"] = std::vector<double>{t.core_max[0], t.core_max[1]};
      jt["bounds_min"] = vec (t.stats.min);
      jt["bounds_max"] = vec (t.stats.max);
      tiles.push_back (jt);
    }
    manifest["tiles"] = tiles;

    // Into place in one commit: the tiles, then the manifest (the completion marker).
    std::vector<std::string> finals;
    for (const std::string& p : paths) {
      finals.push_back (tiledir + "/" + fs::path (p).filename ().string ());
      out.adopt (p, finals.back ());
    }
    try {
      out.writeText (manifest_path, json::dump (manifest, 2) + "\n");
      out.commit ();
    }
    catch (...) {
      // No tile without its manifest. TILEDIR held no tile when the run began (checked
      // above, under its lock), so a tile at a final name is one this commit moved there.
      for (const std::string& f : finals)
        std::remove (f.c_str ());
      throw;
    }

    std::uint64_t stored = 0;
    for (std::size_t k : used)
      stored += grid[k].stats.count;
    std::cout << "pcl_subsym_tile: " << input << ": " << rows << " points into " << used.size () << " tiles (" << g0
              << " x " << g1 << " grid in " << plane << ", tile " << tile_size << ", overlap " << overlap << "), "
              << stored << " tile points (" << std::fixed << std::setprecision (2)
              << static_cast<double> (stored) / static_cast<double> (std::max<std::uint64_t> (1, finite)) << "x), "
              << total.toc () / 1000.0 << " s\n";
    return 0;
  });
}
