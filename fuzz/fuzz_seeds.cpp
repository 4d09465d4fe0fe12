/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * libFuzzer harness of the SEEDS.txt reader: the input is parsed by parseSeeds and,
 * through a scratch file, by loadSeeds. InputError is the documented rejection; a
 * result that breaks what seeds_io.h promises (at least 2 examples of one point count,
 * at least 3, finite coordinates) is a finding like a crash.
 */
#include "fuzz_common.h"

#include <pcl_subsym/io/input_error.h>
#include <pcl_subsym/io/seeds_io.h>

#include <cstddef>
#include <cstdint>
#include <string>

namespace
{
pcl_subsym_fuzz::ScratchFile&
scratch ()
{
  static pcl_subsym_fuzz::ScratchFile file (".txt");
  return file;
}

void
checkSeeds (const pcl_subsym::SeedExamples& s)
{
  using pcl_subsym_fuzz::finding;
  if (s.numExamples () < 2 || s.tags.size () != s.numExamples () || s.lines.size () != s.numExamples ())
    finding ("parseSeeds: fewer than 2 examples, or tags/lines/points of different lengths");
  for (std::size_t e = 0; e < s.numExamples (); ++e) {
    if (s.points[e].size () < 3 || s.points[e].size () != s.pointsPerExample () ||
        s.lines[e].size () != s.points[e].size ())
      finding ("parseSeeds: example '" + s.tags[e] + "' has a bad point count");
    for (const auto& p : s.points[e])
      if (!p.allFinite ())
        finding ("parseSeeds: a non-finite point was accepted");
  }
}
} // namespace

extern "C" int
LLVMFuzzerTestOneInput (const std::uint8_t* data, std::size_t size)
{
  const std::string text (reinterpret_cast<const char*> (data), size);
  pcl_subsym_fuzz::expect<pcl_subsym::InputError> ("parseSeeds",
                                                   [&] { checkSeeds (pcl_subsym::parseSeeds (text, "SEEDS.txt")); });

  const std::string& path = scratch ().write (data, size);
  pcl_subsym_fuzz::expect<pcl_subsym::InputError> ("loadSeeds", [&] { checkSeeds (pcl_subsym::loadSeeds (path)); });
  scratch ().remove ();
  return 0;
}
