/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * libFuzzer harness of the point cloud loaders: the input is written to a scratch file
 * with the extension FUZZ_EXTENSION (".pcd", ".ply", ".obj" or ".xyz"; the build compiles
 * this file once per format) and read by loadCloud and loadFileRows. InputError is the
 * documented rejection; any other exception, a sanitizer report or a broken promise of
 * cloud_io.h about the result is a finding.
 */
#include "fuzz_common.h"

#include <pcl_subsym/io/cloud_io.h>

#include <cstddef>
#include <cstdint>
#include <string>

#ifndef FUZZ_EXTENSION
#error "compile with -DFUZZ_EXTENSION=\".pcd\" (or .ply, .obj, .xyz)"
#endif

namespace
{
pcl_subsym_fuzz::ScratchFile&
scratch ()
{
  static pcl_subsym_fuzz::ScratchFile file (FUZZ_EXTENSION);
  return file;
}

/** \brief What cloud_io.h promises about a cloud loadCloud returned. */
void
checkLoaded (const pcl_subsym::LoadedCloud& c)
{
  using pcl_subsym_fuzz::finding;
  if (!c.cloud)
    finding ("loadCloud returned no cloud");
  if (c.input_index.size () != c.cloud->size ())
    finding ("loadCloud: input_index has " + std::to_string (c.input_index.size ()) + " entries for " +
             std::to_string (c.cloud->size ()) + " points");
  if (c.cloud->size () + c.num_dropped != c.num_input_points)
    finding ("loadCloud: kept + dropped != num_input_points");
  for (const std::size_t row : c.input_index)
    if (row >= c.num_input_points)
      finding ("loadCloud: input_index entry " + std::to_string (row) + " beyond the file's rows");
  for (const auto& f : c.polygons)
    for (const auto v : f.vertices)
      if (static_cast<long long> (v) < 0 || static_cast<std::size_t> (v) >= c.cloud->size ())
        finding ("loadCloud: a polygon refers to vertex " + std::to_string (v) + " beyond the cloud");
  for (const auto& p : *c.cloud)
    if (!p.getVector3fMap ().allFinite ())
      finding ("loadCloud: a non-finite point was kept");
}
} // namespace

extern "C" int
LLVMFuzzerInitialize (int*, char***)
{
  pcl_subsym_fuzz::initialiseCloudHarness ();
  return 0;
}

extern "C" int
LLVMFuzzerTestOneInput (const std::uint8_t* data, std::size_t size)
{
  const std::string& path = scratch ().write (data, size);

  std::size_t loaded_rows = 0;
  const bool loaded = pcl_subsym_fuzz::expectLoadCloud (path, [&] (const pcl_subsym::LoadedCloud& c) {
    checkLoaded (c);
    loaded_rows = c.num_input_points;
  });

  std::size_t blob_rows = 0;
  const bool rows = pcl_subsym_fuzz::expect<pcl_subsym::InputError> ("loadFileRows", [&] {
    const pcl::PCLPointCloud2 blob = pcl_subsym::loadFileRows (path);
    blob_rows = static_cast<std::size_t> (blob.width) * blob.height;
  });
  // loadFileRows reads the same rows as loadCloud (one per point it counted): a file
  // loadCloud accepts must give as many rows.
  if (loaded && !rows)
    pcl_subsym_fuzz::finding ("loadFileRows rejects a file loadCloud accepts");
  if (loaded && rows && blob_rows != loaded_rows)
    pcl_subsym_fuzz::finding ("loadFileRows gives " + std::to_string (blob_rows) + " rows, loadCloud counted " +
                              std::to_string (loaded_rows));

  scratch ().remove ();
  return 0;
}
