/*
 * pcl_subsym — the header parsers and number readers the point file readers share (not
 * installed): the whole-file loaders (cloud_io.cpp, las_io.cpp) and the record stream
 * (point_stream.cpp) check a file's header the same way, with the same messages.
 */
#pragma once

#include <pcl_subsym/io/input_error.h>

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <istream>
#include <string>
#include <utility>
#include <vector>

namespace pcl_subsym
{
namespace detail
{

/** The extension of path with its dot, lower case ("" when it has none). */
std::string
lowerExtension (const std::string& path);

/** a × b, or an InputError when the product does not fit (sizes a header announces are
  * multiplied before anything is allocated, and a wrapped product would pass every later
  * check). */
std::size_t
checkedProduct (std::size_t a, std::size_t b, const std::string& path, const std::string& what);

/** a + b, or an InputError when the sum does not fit. */
std::size_t
checkedSum (std::size_t a, std::size_t b, const std::string& path, const std::string& what);

/** A header count: decimal digits only, at most 2^63. */
std::size_t
headerNumber (const std::string& v, const std::string& path, const std::string& where);

/** Every token of an ASCII body row is a number (strtod's syntax, nan and inf included);
  * the count is returned, or −1 at the first token that is not (copied to bad). The
  * values go to `values` when it is given. */
long
countNumbers (const std::string& line, std::string& bad, std::vector<double>* values = nullptr);

/** Parse one number token entirely (strtod: accepts nan/inf and exponents). */
bool
parseNumber (const std::string& tok, double& value);

/** Split an XYZ text row: runs of blanks separate, and so does one ',' or ';' with blanks
  * around it. Two ',' / ';' with nothing between them (x,,y) are an empty field: false.
  * One trailing separator (a habit of spreadsheet exports) is allowed. */
bool
splitXyzRow (const std::string& line, std::vector<std::string>& toks);

/** What one line of an XYZ text file is. */
enum class XyzLine {
  Skip,   ///< blank, or a comment ('#' or "//")
  Header, ///< the first other line, when it is words only (column names) or one integer (a .pts count)
  Point   ///< at least 3 numbers, all numbers: values holds them
};

/** Classify and parse one XYZ text line (a trailing '\r' is dropped from line). first is
  * true until the first line that is not skipped, and is cleared by this call.
  * \throws InputError naming path and lineno for an empty field, a word in a row of
  * numbers, or fewer than 3 numbers */
XyzLine
parseXyzLine (std::string& line, bool& first, std::vector<std::string>& toks, std::vector<double>& values,
              const std::string& path, std::size_t lineno);

/** A checked PCD header (every keyword of the format, in any order, each once; comment
  * lines skipped). counts has one entry per field (1 where the header has no COUNT). */
struct PcdHeader
{
  std::vector<std::string> names, types;
  std::vector<std::size_t> sizes, counts;
  std::size_t width = 0, height = 1, points = 0;
  std::vector<double> viewpoint;
  std::string data;             ///< ascii, binary or binary_compressed (not yet checked)
  std::size_t header_lines = 0; ///< lines up to and including DATA
  std::size_t point_bytes = 0;  ///< Σ size × count
  std::size_t point_values = 0; ///< Σ count: the numbers of an ASCII row
  std::streamoff body = 0;      ///< where the body starts
};

/** Read and check a PCD header from the start of in, which is left at the body.
  * \throws InputError naming path and the bad line */
PcdHeader
readPcdHeader (std::istream& in, const std::string& path);

/** One element of a PLY header: its count, and per property its size (fixed) or its
  * count's size and item size (list), name, type (a list's item type) and header line. */
struct PlyElement
{
  std::string name;
  std::size_t count = 0, min_bytes = 0, properties = 0;
  bool fixed = true;
  std::vector<std::pair<std::size_t, std::size_t>> layout;
  std::vector<bool> is_list;
  std::vector<std::string> names, types, lines;
};

/** A checked PLY header. */
struct PlyHeader
{
  std::string format;               ///< ascii, binary_little_endian or binary_big_endian
  std::vector<PlyElement> elements; ///< in header order
  std::size_t lines = 0;            ///< lines up to and including end_header
  std::streamoff body = 0;
};

/** Read and check a PLY header from the start of in, which is left at the body.
  * \throws InputError naming path and the bad line */
PlyHeader
readPlyHeader (std::istream& in, const std::string& path);

/** The fields of a checked LAS header (see readLas for what is checked). */
struct LasHeader
{
  int minor = 0;
  std::uint32_t header_size = 0, offset_to_points = 0, num_vlrs = 0;
  int format = 0;
  std::uint16_t record_length = 0;
  std::uint64_t count = 0;
  double scale[3] = {1, 1, 1}, offset[3] = {0, 0, 0};
  std::uint64_t file_size = 0;
};

/** Open path into in and read and check its LAS header; the point count is checked
  * against the file's length.
  * \throws InputError as readLas does */
LasHeader
readLasHeader (std::ifstream& in, const std::string& path);

} // namespace detail
} // namespace pcl_subsym
