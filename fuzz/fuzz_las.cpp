/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * libFuzzer harness of the LAS reader: the input is written to a scratch .las file and
 * read by readLas. InputError is the documented rejection. A blob it returns must be
 * consistent (its data exactly width x point_step bytes, height 1, the x y z fields
 * inside a row), writing it with writeLas and reading it back must give as many points,
 * and loadCloud must take the file too (or reject it with InputError, e.g. as
 * degenerate) with one row per record. loadCloud runs only on files readLas accepts:
 * it rejects the others through readLas itself, and its normal estimation is slow.
 */
#include "fuzz_common.h"

#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/io/las_io.h>

#include <pcl/PCLPointField.h>
#include <pcl/common/io.h>

#include <cstddef>
#include <cstdint>
#include <string>

namespace
{
pcl_subsym_fuzz::ScratchFile&
scratch ()
{
  static pcl_subsym_fuzz::ScratchFile file (".las");
  return file;
}

pcl_subsym_fuzz::ScratchFile&
rewritten ()
{
  static pcl_subsym_fuzz::ScratchFile file ("_rewritten.las");
  return file;
}

void
checkBlob (const pcl::PCLPointCloud2& blob)
{
  using pcl_subsym_fuzz::finding;
  if (blob.height != 1)
    finding ("readLas: height " + std::to_string (blob.height) + ", not 1");
  if (static_cast<std::size_t> (blob.width) * blob.point_step != blob.data.size () ||
      static_cast<std::size_t> (blob.row_step) != static_cast<std::size_t> (blob.width) * blob.point_step)
    finding ("readLas: data size / row_step disagree with width x point_step");
  int xyz = 0;
  for (const auto& f : blob.fields) {
    const std::size_t bytes = pcl::getFieldSize (f.datatype) * f.count;
    if (bytes == 0 || f.offset + bytes > blob.point_step)
      finding ("readLas: field '" + f.name + "' lies outside the point record");
    xyz += f.name == "x" || f.name == "y" || f.name == "z";
  }
  if (xyz != 3)
    finding ("readLas: the blob lacks x, y or z");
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
  pcl::PCLPointCloud2 blob;
  const bool read = pcl_subsym_fuzz::expect<pcl_subsym::InputError> ("readLas", [&] {
    blob = pcl_subsym::readLas (path);
    checkBlob (blob);
  });
  if (read)
    pcl_subsym_fuzz::expectLoadCloud (path, [&] (const pcl_subsym::LoadedCloud& c) {
      if (c.num_input_points != blob.width)
        pcl_subsym_fuzz::finding ("loadCloud counted " + std::to_string (c.num_input_points) + " rows, readLas read " +
                                  std::to_string (blob.width));
    });
  scratch ().remove ();
  if (!read || blob.width == 0)
    return 0;

  // writeLas refuses (OutputError) what it cannot store, e.g. non-finite coordinates
  // from a huge scale factor; whatever it writes must read back with every point.
  bool written = pcl_subsym_fuzz::expect<pcl_subsym::OutputError> (
      "writeLas", [&] { pcl_subsym::writeLas (rewritten ().path (), blob); });
  if (written) {
    pcl_subsym_fuzz::expect<> ("readLas of writeLas's output", [&] {
      const pcl::PCLPointCloud2 again = pcl_subsym::readLas (rewritten ().path ());
      if (again.width != blob.width)
        pcl_subsym_fuzz::finding ("LAS round trip: " + std::to_string (blob.width) + " points written, " +
                                  std::to_string (again.width) + " read back");
    });
  }
  rewritten ().remove ();
  return 0;
}
