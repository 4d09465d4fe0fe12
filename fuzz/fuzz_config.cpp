/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * libFuzzer harness of the configuration reader: the input is parsed by json::parse
 * (nlohmann's parser with our checks) and, through a scratch .json file, by
 * Parameters::loadFile followed by validate (what the tools do with --config).
 * json::Error and ParameterError are the documented rejections. A document that parses
 * must also survive a round trip through json::dump, in both layouts: the tools write
 * what they read.
 */
#include "fuzz_common.h"

#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/pipeline/parameters.h>

#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <string>

namespace
{
pcl_subsym_fuzz::ScratchFile&
scratch ()
{
  static pcl_subsym_fuzz::ScratchFile file (".json");
  return file;
}
} // namespace

extern "C" int
LLVMFuzzerInitialize (int*, char***)
{
  pcl_subsym_fuzz::quietPcl ();
  return 0;
}

extern "C" int
LLVMFuzzerTestOneInput (const std::uint8_t* data, std::size_t size)
{
  namespace json = pcl_subsym::json;
  const std::string text (reinterpret_cast<const char*> (data), size);

  nlohmann::ordered_json v;
  const bool parsed = pcl_subsym_fuzz::expect<json::Error> ("json::parse", [&] { v = json::parse (text); });
  if (parsed) {
    // Nothing may throw here: the text was valid, so its dump must be too.
    pcl_subsym_fuzz::expect<> ("json round trip (one line)", [&] { json::parse (json::dump (v, -1)); });
    pcl_subsym_fuzz::expect<> ("json round trip (indented)", [&] { json::parse (json::dump (v, 2)); });
  }

  const std::string& path = scratch ().write (data, size);
  pcl_subsym_fuzz::expect<json::Error, pcl_subsym::ParameterError> ("Parameters::loadFile", [&] {
    pcl_subsym::Parameters params;
    params.loadFile (path);
    params.validate ();
    json::parse (json::dump (params.toJson ()));
  });
  scratch ().remove ();
  return 0;
}
