#include <pcl_subsym/search/kdtree.h>
#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/features/normal_orientation.h>
#include <pcl_subsym/io/las_io.h>
#include <pcl_subsym/order_statistics.h>

#include "format_detail.h"

#include <pcl/PCLPointCloud2.h>
#include <pcl/PolygonMesh.h>
#include <pcl/common/common.h>
#include <pcl/common/io.h>
#include <pcl/common/pca.h>
#include <pcl/conversions.h>
#include <pcl/features/normal_3d.h>
#include <pcl/features/normal_3d_omp.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/kdtree/kdtree_flann.h>

#include <algorithm>
#include <cstdio>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <queue>
#include <type_traits>
#include <set>
#include <sstream>

#include <omp.h>

namespace fs = std::filesystem;

namespace pcl_subsym
{

namespace detail
{
std::string
lowerExtension (const std::string& path)
{
  std::string ext = fs::path (path).extension ().string ();
  std::transform (ext.begin (), ext.end (), ext.begin (), [] (unsigned char c) { return std::tolower (c); });
  return ext;
}

/** a × b, or an InputError when the product does not fit (sizes announced by a header
  * are multiplied before anything is allocated, and a wrapped product would pass every
  * later check). */
std::size_t
checkedProduct (std::size_t a, std::size_t b, const std::string& path, const std::string& what)
{
  std::size_t r = 0;
  if (__builtin_mul_overflow (a, b, &r))
    throw InputError (path, what + " overflows (" + std::to_string (a) + " x " + std::to_string (b) + ")");
  return r;
}

std::size_t
checkedSum (std::size_t a, std::size_t b, const std::string& path, const std::string& what)
{
  std::size_t r = 0;
  if (__builtin_add_overflow (a, b, &r))
    throw InputError (path, what + " overflows");
  return r;
}

/** A header count: decimal digits only, at most 2^63. */
std::size_t
headerNumber (const std::string& v, const std::string& path, const std::string& where)
{
  if (v.empty () || v.find_first_not_of ("0123456789") != std::string::npos)
    throw InputError (path, "bad number '" + v.substr (0, 40) + "' " + where);
  if (v.size () > 18 && (v.size () > 19 || v > "9223372036854775807"))
    throw InputError (path,
                      "number " + v.substr (0, 40) + (v.size () > 40 ? "..." : "") + " " + where + " is too large");
  return static_cast<std::size_t> (std::stoull (v));
}

/** Every token of an ASCII body row is a number (strtod's syntax, nan and inf
  * included); the count is returned, or −1 at the first token that is not. The values
  * go to `values` when it is given. */
long
countNumbers (const std::string& line, std::string& bad, std::vector<double>* values)
{
  if (values)
    values->clear ();
  long n = 0;
  const char* p = line.c_str ();
  const char* end = p + line.size ();
  while (p < end) {
    while (p < end && (*p == ' ' || *p == '\t' || *p == '\r'))
      ++p;
    if (p >= end)
      break;
    const char* q = p;
    while (q < end && *q != ' ' && *q != '\t' && *q != '\r')
      ++q;
    const std::string tok (p, q);
    char* e = nullptr;
    const double v = std::strtod (tok.c_str (), &e);
    if (tok.empty () || e != tok.c_str () + tok.size ()) {
      bad = tok.substr (0, 40);
      return -1;
    }
    if (values)
      values->push_back (v);
    ++n;
    p = q;
  }
  return n;
}

/** Parse one number token entirely (strtod: accepts nan/inf and exponents). */
bool
parseNumber (const std::string& tok, double& value)
{
  if (tok.empty ())
    return false;
  const char* b = tok.c_str ();
  char* e = nullptr;
  value = std::strtod (b, &e);
  return e == b + tok.size ();
}

/** Split an XYZ text row: runs of blanks separate, and so does one ',' or ';' with
  * blanks around it. Two ',' / ';' with nothing between them (x,,y) are an empty field:
  * false. One trailing separator (a habit of spreadsheet exports) is allowed. */
bool
splitXyzRow (const std::string& line, std::vector<std::string>& toks)
{
  toks.clear ();
  std::string cur;
  bool pending_separator = false; // a ',' or ';' seen since the last token
  bool any = false;
  for (const char c : line) {
    const bool blank = c == ' ' || c == '\t';
    const bool separator = c == ',' || c == ';';
    if (blank || separator) {
      if (!cur.empty ()) {
        toks.push_back (cur);
        cur.clear ();
        pending_separator = false;
      }
      if (separator) {
        if (pending_separator || !any)
          return false;
        pending_separator = true;
      }
    }
    else {
      cur += c;
      any = true;
    }
  }
  if (!cur.empty ())
    toks.push_back (cur);
  return true;
}

PcdHeader
readPcdHeader (std::istream& in, const std::string& path)
{
  std::string line;
  std::size_t nfields = 0, nsize = 0, ntype = 0, ncount = 0, points = 0, width = 0, height = 1;
  std::size_t point_bytes = 0, point_values = 0;
  std::vector<std::size_t> sizes, counts;
  std::vector<std::string> names, types;
  std::vector<double> viewpoint = {0, 0, 0, 1, 0, 0, 0};
  std::string data;
  bool have_points = false, have_width = false;
  int keyword_lines = 0;
  std::set<std::string> seen;
  std::size_t header_lines = 0; // for messages that name a body row's line in the file
  for (std::size_t lineno = 1; std::getline (in, line); ++lineno) {
    header_lines = lineno;
    if (!line.empty () && line.back () == '\r')
      line.pop_back ();
    if (line.empty () || line[0] == '#')
      continue;
    if (++keyword_lines > 20)
      throw InputError (path, "not a valid PCD file (no DATA line after the header's keywords)");
    if (line.find ('\0') != std::string::npos)
      throw InputError (path, "not a valid PCD file (a NUL byte on header line " + std::to_string (lineno) + ")");
    std::istringstream ls (line);
    std::string key;
    ls >> key;
    std::vector<std::string> vals;
    for (std::string v; ls >> v;)
      vals.push_back (v);
    const std::string where = "on header line " + std::to_string (lineno);
    const auto number = [&] (const std::string& v) { return headerNumber (v, path, where); };
    // A keyword twice would be read one way here and another way by PCL.
    if (!seen.insert (key).second)
      throw InputError (path, "not a valid PCD file (a second " + key.substr (0, 40) + " line, line " +
                                  std::to_string (lineno) + ")");
    if (key == "VERSION")
      continue;
    if (key == "VIEWPOINT") {
      double v = 0.0;
      if (vals.size () != 7 || !std::all_of (vals.begin (), vals.end (), [&] (const std::string& t) {
            return parseNumber (t, v) && std::isfinite (v);
          }))
        throw InputError (path, "not a valid PCD file (VIEWPOINT needs 7 finite numbers, line " +
                                    std::to_string (lineno) + ")");
      for (int k = 0; k < 7; ++k)
        parseNumber (vals[k], viewpoint[k]);
      continue;
    }
    if (key == "FIELDS") {
      nfields = vals.size ();
      names = vals;
    }
    else if (key == "SIZE") {
      nsize = vals.size ();
      for (const auto& v : vals) {
        sizes.push_back (number (v));
        if (sizes.back () != 1 && sizes.back () != 2 && sizes.back () != 4 && sizes.back () != 8)
          throw InputError (path, "not a valid PCD file (field size " + v + ")");
      }
    }
    else if (key == "TYPE") {
      ntype = vals.size ();
      types = vals;
      for (const auto& v : vals)
        if (v != "I" && v != "U" && v != "F")
          throw InputError (path, "not a valid PCD file (field type '" + v.substr (0, 40) + "')");
    }
    else if (key == "COUNT") {
      ncount = vals.size ();
      for (const auto& v : vals)
        counts.push_back (number (v));
    }
    else if (key == "WIDTH" && vals.size () == 1) {
      width = number (vals[0]);
      have_width = true;
    }
    else if (key == "HEIGHT" && vals.size () == 1)
      height = number (vals[0]);
    else if (key == "POINTS" && vals.size () == 1) {
      points = number (vals[0]);
      have_points = true;
    }
    else if (key == "DATA" && vals.size () == 1) {
      data = vals[0];
      break;
    }
    else
      throw InputError (path, "not a valid PCD file (unexpected header line " + std::to_string (lineno) + ")");
  }
  if (data.empty ())
    throw InputError (path, "not a valid PCD file (no DATA line in the header)");
  if (nfields == 0 || nsize != nfields || ntype != nfields || (ncount && ncount != nfields))
    throw InputError (path, "not a valid PCD file (FIELDS, SIZE, TYPE and COUNT disagree)");
  if (!have_points && !have_width)
    throw InputError (path, "not a valid PCD file (no POINTS or WIDTH)");
  const std::size_t grid = checkedProduct (width, height, path, "WIDTH x HEIGHT");
  if (!have_points)
    points = grid;
  if (have_width && grid != points)
    throw InputError (path, "not a valid PCD file (WIDTH x HEIGHT differs from POINTS)");
  for (std::size_t f = 0; f < nfields; ++f) {
    const std::size_t count = ncount ? counts[f] : 1;
    point_values = checkedSum (point_values, count, path, "the point's element count");
    point_bytes =
        checkedSum (point_bytes, checkedProduct (sizes[f], count, path, "the point size"), path, "the point size");
  }
  if (point_bytes == 0)
    throw InputError (path, "not a valid PCD file (every field has COUNT 0)");
  // PCL keeps the point size and the counts in 32 bits.
  if (point_bytes > std::numeric_limits<std::uint32_t>::max ())
    throw InputError (path, "not a valid PCD file (a point of " + std::to_string (point_bytes) + " bytes)");
  PcdHeader h;
  h.names = names;
  h.types = types;
  h.sizes = sizes;
  h.counts.resize (nfields, 1);
  if (ncount)
    h.counts = counts;
  h.width = have_width ? width : points;
  h.height = have_width ? height : 1;
  h.points = points;
  h.viewpoint = viewpoint;
  h.data = data;
  h.header_lines = header_lines;
  h.point_bytes = point_bytes;
  h.point_values = point_values;
  h.body = in.tellg ();
  return h;
}

PlyHeader
readPlyHeader (std::istream& in, const std::string& path)
{
  std::string line;
  if (!std::getline (in, line) || (line != "ply" && line != "ply\r"))
    throw InputError (path, "not a valid PLY file (no 'ply' magic line)");
  std::string format;
  std::vector<PlyElement> elements;
  bool ended = false;
  const auto type_size = [] (const std::string& t) -> std::size_t {
    if (t == "char" || t == "uchar" || t == "int8" || t == "uint8")
      return 1;
    if (t == "short" || t == "ushort" || t == "int16" || t == "uint16")
      return 2;
    if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32")
      return 4;
    if (t == "double" || t == "float64")
      return 8;
    return 0;
  };
  std::size_t lineno = 1;
  for (int keyword_lines = 0; std::getline (in, line);) {
    ++lineno;
    if (!line.empty () && line.back () == '\r')
      line.pop_back ();
    if (line.find ('\0') != std::string::npos)
      throw InputError (path, "not a valid PLY file (a NUL byte on header line " + std::to_string (lineno) + ")");
    // A PLY header is text: a control character (other than a tab) is not a word
    // separator to us, and PCL's parser reads such a line otherwise than we do (a control
    // byte between two property lines made PCL size a vertex list we had checked under
    // another layout, and assert).
    for (const char c : line)
      if ((static_cast<unsigned char> (c) < 0x20 && c != '\t') || c == 0x7f) {
        char code[8];
        std::snprintf (code, sizeof (code), "0x%02x", static_cast<unsigned> (static_cast<unsigned char> (c)));
        throw InputError (path, "not a valid PLY file (control character " + std::string (code) + " on header line " +
                                    std::to_string (lineno) + ")");
      }
    std::istringstream ls (line);
    std::string key;
    ls >> key;
    if (key == "comment" || key == "obj_info" || key.empty ())
      continue;
    if (++keyword_lines > 10000)
      break;
    const std::string where = "on header line " + std::to_string (lineno);
    if (key == "format") {
      if (!format.empty ())
        throw InputError (path, "not a valid PLY file (a second format line, line " + std::to_string (lineno) + ")");
      ls >> format;
    }
    else if (key == "element") {
      std::string name, count;
      ls >> name >> count;
      if (name.empty () || count.empty ())
        throw InputError (path, "not a valid PLY file (bad element line " + std::to_string (lineno) + ")");
      if (std::any_of (elements.begin (), elements.end (), [&] (const PlyElement& x) { return x.name == name; }))
        throw InputError (path, "not a valid PLY file (a second element '" + name.substr (0, 40) + "', line " +
                                    std::to_string (lineno) + ")");
      PlyElement e;
      e.name = name;
      e.count = headerNumber (count, path, where);
      elements.push_back (e);
    }
    else if (key == "property") {
      if (elements.empty ())
        throw InputError (path,
                          "not a valid PLY file (a property before any element, line " + std::to_string (lineno) + ")");
      PlyElement& e = elements.back ();
      std::string type;
      ls >> type;
      std::size_t size = 0;
      if (type == "list") {
        std::string count_type, item_type;
        ls >> count_type >> item_type;
        size = type_size (count_type);
        if (size == 0 || type_size (item_type) == 0 || count_type == "float" || count_type == "double" ||
            count_type == "float32" || count_type == "float64")
          throw InputError (path, "not a valid PLY file (bad list property on line " + std::to_string (lineno) + ")");
        e.fixed = false;
        e.layout.emplace_back (size, type_size (item_type));
        std::string name;
        ls >> name;
        e.names.push_back (name);
        e.types.push_back (item_type);
        e.is_list.push_back (true);
      }
      else if ((size = type_size (type)) == 0)
        throw InputError (path, "not a valid PLY file (unknown property type '" + type.substr (0, 40) + "')");
      else {
        std::string name;
        ls >> name;
        e.names.push_back (name);
        e.types.push_back (type);
        e.layout.emplace_back (size, 0);
        e.is_list.push_back (false);
      }
      e.lines.push_back (line);
      e.min_bytes += size;
      ++e.properties;
    }
    else if (key == "end_header") {
      ended = true;
      break;
    }
    else
      throw InputError (path, "not a valid PLY file (unexpected header line " + std::to_string (lineno) + ")");
  }
  if (!ended)
    throw InputError (path, "not a valid PLY file (no end_header)");
  if (format != "ascii" && format != "binary_little_endian" && format != "binary_big_endian")
    throw InputError (path, "not a valid PLY file (format '" + format.substr (0, 40) + "')");
  PlyHeader h;
  h.format = format;
  h.elements = std::move (elements);
  h.lines = lineno;
  h.body = in.tellg ();
  return h;
}

XyzLine
parseXyzLine (std::string& line, bool& first, std::vector<std::string>& toks, std::vector<double>& values,
              const std::string& path, std::size_t lineno)
{
  if (!line.empty () && line.back () == '\r')
    line.pop_back ();
  const std::size_t b = line.find_first_not_of (" \t");
  if (b == std::string::npos || line[b] == '#' || line.compare (b, 2, "//") == 0)
    return XyzLine::Skip;
  if (!splitXyzRow (line, toks))
    throw InputError (path, "line " + std::to_string (lineno) + ": an empty field (two separators in a row)");
  if (toks.empty ())
    return XyzLine::Skip;
  values.assign (toks.size (), 0.0);
  std::size_t bad = toks.size (), numeric = 0;
  for (std::size_t t = 0; t < toks.size (); ++t) {
    if (parseNumber (toks[t], values[t]))
      ++numeric;
    else if (bad == toks.size ())
      bad = t;
  }
  if (first) {
    first = false;
    // Column names ("x y z nx ny nz"), or the point count of a .pts file.
    if (numeric == 0 || (toks.size () == 1 && toks[0].find_first_not_of ("0123456789") == std::string::npos))
      return XyzLine::Header;
  }
  if (bad != toks.size ())
    throw InputError (path, "line " + std::to_string (lineno) + ": '" + toks[bad] +
                                "' is not a number (expected x y z [more columns])");
  if (toks.size () < 3)
    throw InputError (path, "line " + std::to_string (lineno) + ": expected at least 3 numbers (x y z), found " +
                                std::to_string (toks.size ()));
  return XyzLine::Point;
}

} // namespace detail

using namespace detail;

namespace
{

/** LZF decompression (the format of PCD's binary_compressed bodies), every copy checked
  * against both buffers. Returns the bytes written, or 0 on a corrupt stream. */
std::size_t
lzfDecompress (const std::uint8_t* in, std::size_t in_len, std::uint8_t* out, std::size_t out_len)
{
  const std::uint8_t* ip = in;
  const std::uint8_t* const in_end = in + in_len;
  std::uint8_t* op = out;
  std::uint8_t* const out_end = out + out_len;
  while (ip < in_end) {
    const unsigned ctrl = *ip++;
    if (ctrl < 32) { // a literal run of ctrl + 1 bytes
      const std::size_t len = ctrl + 1;
      if (static_cast<std::size_t> (out_end - op) < len || static_cast<std::size_t> (in_end - ip) < len)
        return 0;
      std::memcpy (op, ip, len);
      op += len;
      ip += len;
      continue;
    }
    std::size_t len = ctrl >> 5; // a back reference
    if (len == 7) {
      if (ip >= in_end)
        return 0;
      len += *ip++;
    }
    if (ip >= in_end)
      return 0;
    const std::size_t back = ((ctrl & 0x1f) << 8) + *ip++ + 1;
    len += 2;
    if (back > static_cast<std::size_t> (op - out) || static_cast<std::size_t> (out_end - op) < len)
      return 0;
    const std::uint8_t* ref = op - back;
    for (std::size_t k = 0; k < len; ++k) // overlapping copies repeat the pattern
      *op++ = *ref++;
  }
  return static_cast<std::size_t> (op - out);
}

/** Our own PCD reader. pcl::PCDReader trusts its header: a garbage or truncated file
  * crashes it (it segfaults on a file whose "header" is prose, and reads freed memory
  * when the body starts with the word COLUMNS), a count of 10^23 throws from
  * std::stoull, and a count whose product with the point size wraps past 2^64 passes a
  * naive size check. So we read the header and the body ourselves, with checked
  * arithmetic, and fill the blob as PCL would (fields packed in header order, viewpoint
  * translation as the sensor origin):
  *  - header lines are the keywords of the PCD format only (any number of comment lines);
  *  - a binary body is at least POINTS × point size long;
  *  - an ASCII body has exactly POINTS non-empty rows, each of as many numbers as the
  *    fields' element counts add up to (PCL would read a word as 0 and ignore extra
  *    rows without a word). */
void
readPcdFile (const std::string& path, pcl::PCLPointCloud2& blob, Eigen::Vector4f& origin)
{
  std::ifstream in (path, std::ios::binary);
  const PcdHeader h = readPcdHeader (in, path);
  const std::size_t nfields = h.names.size (), points = h.points, point_bytes = h.point_bytes,
                    point_values = h.point_values;
  const std::string& data = h.data;
  std::string line;
  // The blob's fields, packed in header order, as PCL lays them out.
  blob = pcl::PCLPointCloud2 ();
  std::uint32_t offset = 0;
  for (std::size_t f = 0; f < nfields; ++f) {
    pcl::PCLPointField field;
    field.name = h.names[f];
    field.offset = offset;
    field.count = static_cast<std::uint32_t> (h.counts[f]);
    const char t = h.types[f][0];
    const std::size_t size = h.sizes[f];
    field.datatype = t == 'F' && size == 4   ? pcl::PCLPointField::FLOAT32
                     : t == 'F' && size == 8 ? pcl::PCLPointField::FLOAT64
                     : t == 'I' && size == 1 ? pcl::PCLPointField::INT8
                     : t == 'I' && size == 2 ? pcl::PCLPointField::INT16
                     : t == 'I' && size == 4 ? pcl::PCLPointField::INT32
                     : t == 'U' && size == 1 ? pcl::PCLPointField::UINT8
                     : t == 'U' && size == 2 ? pcl::PCLPointField::UINT16
                     : t == 'U' && size == 4 ? pcl::PCLPointField::UINT32
                                             : 0;
    if (field.datatype == 0)
      throw InputError (path, "not a valid PCD file (field '" + h.names[f].substr (0, 40) + "' of type " + h.types[f] +
                                  " and size " + std::to_string (size) + ")");
    offset += static_cast<std::uint32_t> (size * field.count);
    blob.fields.push_back (field);
  }
  blob.point_step = static_cast<std::uint32_t> (point_bytes);
  blob.width = static_cast<std::uint32_t> (h.width);
  blob.height = static_cast<std::uint32_t> (h.height);
  const std::string too_many = "too many points for one cloud (4 GiB of point data)";
  const bool fits = static_cast<std::size_t> (blob.width) * blob.height == points &&
                    points <= std::numeric_limits<std::uint32_t>::max () / point_bytes;
  blob.row_step = blob.point_step * blob.width; // fits: checked against 4 GiB below before any data
  blob.is_dense = false;
  origin = Eigen::Vector4f (static_cast<float> (h.viewpoint[0]), static_cast<float> (h.viewpoint[1]),
                            static_cast<float> (h.viewpoint[2]), 0.0f);

  const std::streamoff body = h.body;
  in.seekg (0, std::ios::end);
  const std::size_t remaining = static_cast<std::size_t> (std::max<std::streamoff> (in.tellg () - body, 0));
  const std::string truncated = "truncated PCD data (the header announces " + std::to_string (points) + " points)";
  if (data == "binary") {
    // Division, not multiplication: POINTS x point size may wrap.
    if (points > remaining / point_bytes)
      throw InputError (path, truncated);
    if (!fits)
      throw InputError (path, too_many);
    blob.data.resize (points * point_bytes);
    in.clear ();
    in.seekg (body);
    in.read (reinterpret_cast<char*> (blob.data.data ()), static_cast<std::streamsize> (blob.data.size ()));
    if (!in)
      throw InputError (path, "read error in the PCD data");
  }
  else if (data == "binary_compressed") {
    if (points == 0)
      return;
    in.clear ();
    in.seekg (body);
    std::uint32_t sizes2[2] = {0, 0};
    in.read (reinterpret_cast<char*> (sizes2), sizeof sizes2);
    if (!in || remaining < 8 + static_cast<std::size_t> (sizes2[0]))
      throw InputError (path, truncated);
    std::size_t expected = 0;
    if (__builtin_mul_overflow (points, point_bytes, &expected) || sizes2[1] != expected)
      throw InputError (path, "corrupt compressed PCD data (size disagrees with the header)");
    if (!fits)
      throw InputError (path, too_many);
    std::vector<std::uint8_t> packed (sizes2[0]), columns (expected);
    in.read (reinterpret_cast<char*> (packed.data ()), static_cast<std::streamsize> (packed.size ()));
    if (!in || lzfDecompress (packed.data (), packed.size (), columns.data (), columns.size ()) != expected)
      throw InputError (path, "corrupt compressed PCD data (the LZF stream does not decode to the header's size)");
    // The compressed body stores each field for all points in turn (structure of
    // arrays); the blob wants the points one after the other.
    blob.data.resize (expected);
    std::size_t column = 0;
    for (const auto& f : blob.fields) {
      const std::size_t bytes = pcl::getFieldSize (f.datatype) * f.count;
      for (std::size_t i = 0; i < points; ++i)
        std::memcpy (blob.data.data () + i * point_bytes + f.offset, columns.data () + column + i * bytes, bytes);
      column += points * bytes;
    }
  }
  else if (data == "ascii") {
    in.clear ();
    in.seekg (body);
    std::size_t rows = 0;
    // Every row is at least its numbers, one character each, and their separators: a
    // count of rows the file cannot hold is refused before the points are allocated.
    if (points > remaining / (2 * point_values))
      throw InputError (path, truncated);
    if (!fits)
      throw InputError (path, too_many);
    std::string bad;
    std::size_t lineno = h.header_lines;
    std::vector<double> values;
    while (std::getline (in, line)) {
      ++lineno;
      const long n = countNumbers (line, bad, &values);
      if (n == 0)
        continue;
      if (n < 0)
        throw InputError (path, "line " + std::to_string (lineno) + ": '" + bad + "' is not a number");
      if (static_cast<std::size_t> (n) < point_values && in.peek () == std::ifstream::traits_type::eof ())
        throw InputError (path, truncated + " (the last row, line " + std::to_string (lineno) + ", is cut short)");
      if (static_cast<std::size_t> (n) != point_values)
        throw InputError (path, "line " + std::to_string (lineno) + ": " + std::to_string (n) +
                                    " values, the header's fields take " + std::to_string (point_values));
      if (++rows > points)
        throw InputError (path, "line " + std::to_string (lineno) + ": more rows than the header's POINTS " +
                                    std::to_string (points));
      // The row's numbers into the point's fields, converted to each field's type.
      if (blob.data.empty ())
        blob.data.resize (points * point_bytes); // points rows of point_values numbers fit the file: no wrap
      std::uint8_t* at = blob.data.data () + (rows - 1) * point_bytes;
      std::size_t next = 0;
      for (const auto& f : blob.fields)
        for (std::uint32_t c = 0; c < f.count; ++c) {
          const double v = values[next++];
          std::uint8_t* q = at + f.offset + c * pcl::getFieldSize (f.datatype);
          const auto store = [&] (auto typed) {
            using T = decltype (typed);
            T x;
            if constexpr (std::is_floating_point_v<T>)
              x = static_cast<T> (v);
            else
              x = std::isfinite (v)
                      ? static_cast<T> (std::clamp (v, static_cast<double> (std::numeric_limits<T>::min ()),
                                                    static_cast<double> (std::numeric_limits<T>::max ())))
                      : T (0);
            std::memcpy (q, &x, sizeof x);
          };
          switch (f.datatype) {
          case pcl::PCLPointField::INT8:
            store (std::int8_t ());
            break;
          case pcl::PCLPointField::UINT8:
            store (std::uint8_t ());
            break;
          case pcl::PCLPointField::INT16:
            store (std::int16_t ());
            break;
          case pcl::PCLPointField::UINT16:
            store (std::uint16_t ());
            break;
          case pcl::PCLPointField::INT32:
            store (std::int32_t ());
            break;
          case pcl::PCLPointField::UINT32:
            store (std::uint32_t ());
            break;
          case pcl::PCLPointField::FLOAT32:
            store (float ());
            break;
          default:
            store (double ());
            break;
          }
        }
    }
    if (rows < points)
      throw InputError (path, truncated + ", found " + std::to_string (rows));
  }
  else
    throw InputError (path, "not a valid PCD file (DATA " + data.substr (0, 40) + ")");
}

/** The same for PLY: a well-formed header, and a body that fits what it announces,
  * with checked arithmetic (PCL's PLYReader asserts on a vertex count whose product with
  * the vertex size wraps to 0). A binary body is at least as long as every element's
  * smallest record (list properties at their count field alone) and, when all elements
  * are of fixed size, not longer by a whole vertex; an ASCII body has exactly as many
  * rows as elements, vertex rows of numbers only. */

/** PCL's PLYReader sizes a vertex list property by the first vertex's list and asserts
  * (aborting the process: Debian builds PCL with assertions) when a later vertex's list
  * is longer. In a binary body every vertex's lists must therefore have the first
  * vertex's lengths; we walk the vertex records to check, after the elements before
  * them (which must then be of fixed size). */
void
checkPlyVertexLists (const std::string& path, const std::vector<PlyElement>& elements, bool big_endian,
                     std::streamoff body, std::size_t remaining)
{
  std::size_t skip = 0;
  for (const auto& e : elements) {
    if (e.name != "vertex") {
      if (!e.fixed)
        return;                      // a variable element before the vertices: PCL has no vertex lists to size
      skip += e.count * e.min_bytes; // fits: checked against the body before
      continue;
    }
    if (e.fixed || e.count == 0)
      return;
    std::ifstream in (path, std::ios::binary);
    // pos counts the bytes of the body the records claim (a seek past the end of the
    // file does not fail, so the claim is compared with the body's length itself); only
    // the list counts are read, at their positions.
    std::size_t pos = skip;
    const std::string short_body = "truncated PLY data (the vertex lists run past the end of the file)";
    std::vector<std::uint64_t> first;
    for (std::size_t v = 0; v < e.count; ++v) {
      std::size_t list = 0;
      for (std::size_t p = 0; p < e.layout.size (); ++p) {
        const std::size_t size = e.layout[p].first;
        pos += size;
        if (pos > remaining)
          throw InputError (path, short_body);
        if (!e.is_list[p])
          continue;
        in.seekg (body + static_cast<std::streamoff> (pos - size));
        unsigned char c[4] = {0, 0, 0, 0};
        in.read (reinterpret_cast<char*> (c), static_cast<std::streamsize> (size));
        if (!in)
          throw InputError (path, "truncated PLY data (in the lists of vertex " + std::to_string (v) + ")");
        std::uint64_t n = 0;
        for (std::size_t b = 0; b < size; ++b)
          n |= static_cast<std::uint64_t> (c[big_endian ? size - 1 - b : b]) << (8 * b);
        if (v == 0)
          first.push_back (n);
        else if (n != first[list])
          throw InputError (path, "vertex " + std::to_string (v) + " has a list of " + std::to_string (n) +
                                      " items where the first vertex has " + std::to_string (first[list]) +
                                      " (lists in vertices must all have one length)");
        ++list;
        const std::size_t items = static_cast<std::size_t> (n) * e.layout[p].second; // n < 2^32, item <= 8
        if (items > remaining - pos)
          throw InputError (path, short_body);
        pos += items;
      }
    }
    if (!in)
      throw InputError (path, "truncated PLY data (in the vertex lists)");
    return;
  }
}

void
checkPlyFile (const std::string& path)
{
  std::ifstream in (path, std::ios::binary);
  PlyHeader header = readPlyHeader (in, path);
  const std::string& format = header.format;
  const std::vector<PlyElement>& elements = header.elements;
  using Element = PlyElement;
  std::size_t lineno = header.lines;
  std::string line;
  std::size_t vertices = 0;
  for (const auto& e : elements)
    if (e.name == "vertex")
      vertices = e.count;
  const std::streamoff body = in.tellg ();
  in.seekg (0, std::ios::end);
  const std::size_t remaining = static_cast<std::size_t> (std::max<std::streamoff> (in.tellg () - body, 0));
  const std::string truncated = "truncated PLY data (the header announces " + std::to_string (vertices) + " vertices)";
  if (format == "ascii") {
    in.clear ();
    in.seekg (body);
    std::size_t element = 0, row = 0;
    std::string bad;
    while (std::getline (in, line)) {
      ++lineno;
      const long n = countNumbers (line, bad);
      if (n == 0)
        continue;
      while (element < elements.size () && row == elements[element].count) {
        ++element;
        row = 0;
      }
      if (element == elements.size ())
        throw InputError (path, "line " + std::to_string (lineno) +
                                    ": more rows than the header's elements announce (" + std::to_string (vertices) +
                                    " vertices)");
      const Element& e = elements[element];
      if (n < 0)
        throw InputError (path, "line " + std::to_string (lineno) + ": '" + bad + "' is not a number");
      if (static_cast<std::size_t> (n) < e.properties)
        throw InputError (path, "line " + std::to_string (lineno) + ": " + std::to_string (n) + " values for the " +
                                    std::to_string (e.properties) + " properties of a " + e.name);
      ++row;
    }
    while (element < elements.size () && row == elements[element].count) {
      ++element;
      row = 0;
    }
    if (element < elements.size ())
      throw InputError (path, elements[element].name == "vertex"
                                  ? truncated
                                  : "truncated PLY data (fewer " + elements[element].name + " rows than announced)");
    return;
  }
  // Binary: every element at least count × its smallest record, summed without wrapping.
  std::size_t least = 0;
  bool all_fixed = true;
  for (const auto& e : elements) {
    if (e.count == 0)
      continue;
    if (e.min_bytes == 0)
      throw InputError (path, "not a valid PLY file (element '" + e.name + "' has no properties)");
    // least <= remaining holds here; division, not multiplication: count x size may wrap.
    if (e.count > (remaining - least) / e.min_bytes)
      throw InputError (path, e.name == "vertex" ? truncated
                                                 : "truncated PLY data (the header announces " +
                                                       std::to_string (e.count) + " " + e.name + " records)");
    least += e.count * e.min_bytes;
    all_fixed = all_fixed && e.fixed;
  }
  checkPlyVertexLists (path, elements, format == "binary_big_endian", body, remaining);
  for (const auto& e : elements)
    if (all_fixed && e.name == "vertex" && e.min_bytes && remaining - least >= e.min_bytes)
      throw InputError (path, "the PLY body holds " + std::to_string (remaining - least) +
                                  " bytes more than the header's elements (" + std::to_string (vertices) +
                                  " vertices): a wrong element count?");
}

/** Reads the file into a blob (+ faces). PCL's readers report problems on the console
  * and by return code only; we turn the return code into an InputError. */
void
readBlob (const std::string& path, const std::string& ext, pcl::PCLPointCloud2& blob,
          std::vector<pcl::Vertices>& polygons, Eigen::Vector4f& origin)
{
  origin = Eigen::Vector4f::Zero ();
  if (ext == ".pcd") {
    readPcdFile (path, blob, origin);
    return;
  }
  if (ext == ".ply") {
    checkPlyFile (path);
    pcl::PolygonMesh mesh;
    pcl::PLYReader reader;
    if (reader.read (path, mesh) < 0)
      throw InputError (path, "unreadable or truncated PLY file");
    blob = mesh.cloud;
    polygons = mesh.polygons;
    return;
  }
  if (ext == ".las") {
    blob = readLas (path);
    return;
  }
  if (ext == ".laz")
    throw InputError (path, "LAZ (compressed LAS) is not supported; decompress it first (laszip -i FILE -o FILE.las, "
                            "or pdal translate FILE FILE.las)");
  throw InputError (path,
                    "unknown file extension '" + ext + "' (expected .pcd, .ply, .obj, .las, .xyz, .txt, .pts or .asc)");
}
} // namespace

void
checkDegenerate (const pcl::PointCloud<pcl::PointNormal>& cloud, const std::string& path, std::size_t min_points)
{
  if (cloud.empty ())
    throw InputError (path, "the cloud is empty (no finite points)");
  if (cloud.size () < min_points)
    throw InputError (path, "only " + std::to_string (cloud.size ()) + " finite points; at least " +
                                std::to_string (min_points) + " are needed");
  // Spread by principal components, in double precision about the centroid. 0 = a
  // surface, 1 = a line, 2 = a point.
  const auto degeneracy = [&] (const std::vector<std::size_t>& subset) {
    const std::size_t n = subset.size ();
    const auto at = [&] (std::size_t i) { return cloud[subset[i]].getVector3fMap ().cast<double> (); };
    Eigen::Vector3d mean = Eigen::Vector3d::Zero ();
    for (std::size_t i = 0; i < n; ++i)
      mean += at (i);
    mean /= static_cast<double> (n);
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
    double max_abs = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d d = at (i) - mean;
      cov += d * d.transpose ();
      max_abs = std::max (max_abs, at (i).cwiseAbs ().maxCoeff ());
    }
    cov /= static_cast<double> (n);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es (cov);
    const Eigen::Vector3d ev = es.eigenvalues ().cwiseMax (0.0); // ascending
    // Float coordinates carry ~6e-8 relative rounding; anything within a few hundred ulps
    // of a single point (or of a line) is that point (or that line).
    const double eps = 1e-5 * std::max (max_abs, 1e-30);
    if (std::sqrt (ev[2]) <= eps)
      return 2;
    return std::sqrt (ev[1]) <= std::max (eps, 1e-5 * std::sqrt (ev[2])) ? 1 : 0;
  };
  // A few far outliers dominate the second moments (a facade with one point 10^9 away
  // is a "line" to them, a line with one far point a "surface"): the verdict is the one
  // of the 98 % of points nearest the coordinate-wise median.
  std::vector<double> coord (cloud.size ());
  Eigen::Vector3d median;
  for (int d = 0; d < 3; ++d) {
    for (std::size_t i = 0; i < cloud.size (); ++i)
      coord[i] = cloud[i].getVector3fMap ().cast<double> ()[d];
    median[d] = upperMedian (coord);
  }
  for (std::size_t i = 0; i < cloud.size (); ++i)
    coord[i] = (cloud[i].getVector3fMap ().cast<double> () - median).squaredNorm ();
  const std::size_t keep = std::max<std::size_t> (min_points, cloud.size () - cloud.size () / 50);
  std::vector<double> sorted = coord;
  const double limit = nthSmallest (sorted, keep - 1);
  std::vector<std::size_t> inner;
  for (std::size_t i = 0; i < cloud.size (); ++i)
    if (coord[i] <= limit)
      inner.push_back (i);
  const int verdict = degeneracy (inner);
  const std::string all = inner.size () == cloud.size () ? "all " : "nearly all ";
  if (verdict == 2)
    throw InputError (path, all + std::to_string (inner.size ()) + " points coincide");
  if (verdict == 1)
    throw InputError (path, all + "points lie on one line (no surface to analyse)");
}

double
medianSurfaceVariation (const pcl::PointCloud<pcl::PointNormal>& cloud, int k, std::size_t samples)
{
  if (cloud.size () < 4 || k < 4 || samples == 0)
    return 0.0;
  const auto shared = cloud.makeShared ();
  pcl_subsym::KdTree<pcl::PointNormal> tree;
  tree.setInputCloud (shared);
  const std::size_t n = std::min (samples, cloud.size ());
  const int kk = static_cast<int> (std::min<std::size_t> (cloud.size (), static_cast<std::size_t> (k)));
  std::vector<double> variation (n, 0.0);
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t s = 0; s < static_cast<std::ptrdiff_t> (n); ++s) {
    std::vector<int> idx;
    std::vector<float> d2;
    const std::size_t p = static_cast<std::size_t> (s) * cloud.size () / n;
    tree.nearestKSearch (cloud[p], kk, idx, d2);
    Eigen::Vector3d mean = Eigen::Vector3d::Zero ();
    for (const int j : idx)
      mean += cloud[j].getVector3fMap ().cast<double> ();
    mean /= static_cast<double> (idx.size ());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
    for (const int j : idx) {
      const Eigen::Vector3d d = cloud[j].getVector3fMap ().cast<double> () - mean;
      cov += d * d.transpose ();
    }
    const Eigen::Vector3d ev =
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> (cov, Eigen::EigenvaluesOnly).eigenvalues ().cwiseMax (0.0);
    variation[s] = ev.sum () > 0.0 ? ev[0] / ev.sum () : 0.0;
  }
  return upperMedian (variation);
}

ScaleInfo
computeScale (const pcl::PointCloud<pcl::PointNormal>& cloud)
{
  ScaleInfo s;
  if (cloud.empty ())
    return s;
  pcl::PointNormal lo, hi;
  pcl::getMinMax3D (cloud, lo, hi);
  const Eigen::Vector3d ext = (hi.getVector3fMap () - lo.getVector3fMap ()).cast<double> ();
  s.diagonal = ext.norm ();
  s.longest_side = ext.maxCoeff ();
  if (cloud.size () < 2)
    return s;

  // The spacing is a density, not a nearest-neighbour distance: h = sqrt(area per point),
  // from the ball of the k-th neighbour (k = 16, exact duplicates ignored). For points
  // spread over a surface at density rho, pi rho r_k^2 is Gamma(k, 1) distributed on an
  // i.i.d. (scanner-like) sampling, with median ~ k - 1/3, and about k on even samplings,
  // so h^2 = pi median(r_k^2) / (k - 1/3) measures the same h on random, jittered-grid and
  // scan-line samplings alike. The mean nearest-neighbour distance does not: it is ~0.5 h
  // on an i.i.d. sampling and ~0.85 h on a jittered grid, and every radius derived from it
  // shrank by a third on random samplings.
  constexpr int kNeighbours = 16;
  pcl_subsym::KdTree<pcl::PointNormal> tree;
  tree.setInputCloud (cloud.makeShared ());
  const std::size_t samples = std::min<std::size_t> (cloud.size (), 20000);
  const double stride = static_cast<double> (cloud.size ()) / static_cast<double> (samples);
  const int k = static_cast<int> (std::min<std::size_t> (cloud.size (), 4 * kNeighbours));
  std::vector<int> idx (k);
  std::vector<float> d2 (k);
  std::vector<double> radius2;
  radius2.reserve (samples);
  const int used_k = std::min (kNeighbours, static_cast<int> (cloud.size ()) - 1);
  for (std::size_t i = 0; i < samples; ++i) {
    const std::size_t p = static_cast<std::size_t> (i * stride);
    const int found = tree.nearestKSearch (cloud[p], k, idx, d2);
    int distinct = 0;
    for (int j = 0; j < found; ++j)
      if (d2[j] > 0.0f && ++distinct == used_k) {
        radius2.push_back (static_cast<double> (d2[j]));
        break;
      }
  }
  if (!radius2.empty ()) {
    s.spacing = std::sqrt (M_PI * upperMedian (radius2) / (static_cast<double> (used_k) - 1.0 / 3.0));
  }
  return s;
}

void
estimateNormals (pcl::PointCloud<pcl::PointNormal>& cloud, int k, int threads, const Eigen::Vector4f& sensor_origin)
{
  const auto input = cloud.makeShared ();
  pcl_subsym::SearchKdTree<pcl::PointNormal>::Ptr tree (new pcl_subsym::SearchKdTree<pcl::PointNormal>);
  tree->setInputCloud (input);
  pcl::NormalEstimationOMP<pcl::PointNormal, pcl::PointNormal> ne (static_cast<unsigned> (std::max (threads, 0)));
  ne.setInputCloud (input);
  ne.setSearchMethod (tree);
  ne.setKSearch (k);
  pcl::PointCloud<pcl::PointNormal> normals;
  ne.compute (normals);

  const std::size_t n = cloud.size ();
  std::vector<char> valid (n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f nn = normals[i].getNormalVector3fMap ();
    valid[i] = nn.allFinite () && nn.squaredNorm () > 0.5f;
    cloud[i].getNormalVector3fMap () = valid[i] ? nn : Eigen::Vector3f::Zero ();
    cloud[i].curvature = valid[i] ? normals[i].curvature : 0.0f;
  }

  if (sensor_origin.head<3> ().allFinite ()) {
    for (std::size_t i = 0; i < n; ++i)
      if (valid[i])
        pcl::flipNormalTowardsViewpoint (cloud[i], sensor_origin[0], sensor_origin[1], sensor_origin[2],
                                         cloud[i].normal_x, cloud[i].normal_y, cloud[i].normal_z);
  }
  else {
    orientNormalsConsistently<pcl::PointNormal> (cloud, k, threads, tree); // the tree of the normal estimate
  }

  // Points without an estimate (degenerate neighbourhoods) borrow the nearest valid one.
  std::vector<int> idx;
  std::vector<float> d2;
  for (std::size_t i = 0; i < n; ++i) {
    if (valid[i])
      continue;
    for (std::size_t kk = std::min<std::size_t> (n, 2 * k);; kk = std::min (n, 2 * kk)) {
      tree->nearestKSearch (static_cast<int> (i), static_cast<int> (kk), idx, d2);
      const auto it = std::find_if (idx.begin (), idx.end (), [&] (int j) { return valid[j] != 0; });
      if (it != idx.end ()) {
        cloud[i].getNormalVector3fMap () = cloud[*it].getNormalVector3fMap ();
        break;
      }
      if (kk == n)
        break;
    }
    if (!cloud[i].getNormalVector3fMap ().allFinite () || cloud[i].getNormalVector3fMap ().squaredNorm () < 0.5f)
      cloud[i].getNormalVector3fMap () = Eigen::Vector3f::UnitZ ();
  }
}

namespace
{

std::size_t
rowStep (const pcl::PCLPointCloud2& blob)
{
  return blob.row_step ? blob.row_step : static_cast<std::size_t> (blob.width) * blob.point_step;
}

/** What a file holds before the analysis cloud is built: positions in double, normals
  * if the file has them, the grid shape and sensor origin. */
struct RawPoints
{
  std::vector<Eigen::Vector3d> positions;
  std::vector<Eigen::Vector3f> normals; // empty when the file has none
  std::uint32_t width = 0, height = 1;
  Eigen::Vector4f origin = Eigen::Vector4f::Zero ();
};

bool
isXyzExtension (const std::string& ext)
{
  return ext == ".xyz" || ext == ".txt" || ext == ".pts" || ext == ".asc";
}

/** A Wavefront OBJ file's vertices (v x y z [w], further numbers such as colours
  * ignored), vertex normals and faces (f v, v/vt, v//vn, v/vt/vn; negative indices count
  * back from the last vertex so far). Our own reader, because pcl::OBJReader accepts a
  * face `f a b c` with an uninitialised index and a `v` line with two coordinates. Lines
  * of other kinds (vt, g, o, s, usemtl, mtllib, l, p) are skipped. A vertex gets the
  * normal its first face corner names; when no face names normals and there are as many
  * vn as v lines, they pair in order (point clouds saved as OBJ). */
void
readObjText (const std::string& path, RawPoints& raw, std::vector<pcl::Vertices>& polygons)
{
  std::ifstream in (path, std::ios::binary);
  if (!in)
    throw InputError (path, "cannot open the file for reading");
  std::vector<Eigen::Vector3f> vn;
  std::vector<long long> vertex_normal; // index into vn per vertex, -1 none
  std::string line, tok;
  for (std::size_t lineno = 1; std::getline (in, line); ++lineno) {
    if (!line.empty () && line.back () == '\r')
      line.pop_back ();
    std::istringstream ls (line);
    std::string key;
    if (!(ls >> key) || key[0] == '#')
      continue;
    const auto where = [&] () { return "line " + std::to_string (lineno) + ": "; };
    if (key == "v" || key == "vn") {
      double c[3];
      int n = 0;
      for (; ls >> tok; ++n) {
        double v = 0.0;
        if (!parseNumber (tok, v))
          throw InputError (path, where () + "'" + tok.substr (0, 40) + "' is not a number");
        if (n < 3)
          c[n] = v;
      }
      if (n < 3)
        throw InputError (path, where () + "a '" + key + "' line needs 3 coordinates, found " + std::to_string (n));
      if (key == "v") {
        raw.positions.emplace_back (c[0], c[1], c[2]);
        vertex_normal.push_back (-1);
      }
      else
        vn.emplace_back (Eigen::Vector3d (c[0], c[1], c[2]).cast<float> ());
    }
    else if (key == "f") {
      pcl::Vertices face;
      while (ls >> tok) {
        long long idx[3] = {0, 0, 0};
        std::size_t part = 0, start = 0;
        for (std::size_t i = 0; i <= tok.size () && part < 3; ++i)
          if (i == tok.size () || tok[i] == '/') {
            const std::string field = tok.substr (start, i - start);
            start = i + 1;
            if (!field.empty ()) {
              char* e = nullptr;
              errno = 0;
              const long long v = std::strtoll (field.c_str (), &e, 10);
              if (e != field.c_str () + field.size () || errno == ERANGE || v == 0)
                throw InputError (path,
                                  where () + "'" + tok.substr (0, 40) + "' is not a face corner (v, v/vt, v//vn)");
              idx[part] = v;
            }
            else if (part == 0)
              throw InputError (path, where () + "'" + tok.substr (0, 40) + "' is not a face corner (v, v/vt, v//vn)");
            ++part;
          }
        const auto resolve = [&] (long long v, std::size_t count, const char* what) -> long long {
          const long long r = v < 0 ? static_cast<long long> (count) + v : v - 1;
          if (r < 0 || (v < 0 && r >= static_cast<long long> (count)) || r > std::numeric_limits<int>::max ())
            throw InputError (path,
                              where () + std::string (what) + " index " + std::to_string (v) + " is out of range");
          return r;
        };
        const long long v = resolve (idx[0], raw.positions.size (), "vertex");
        face.vertices.push_back (static_cast<std::uint32_t> (v));
        if (idx[2] != 0) {
          const long long n = resolve (idx[2], vn.size (), "normal");
          if (n >= static_cast<long long> (vn.size ()))
            throw InputError (path, where () + "normal index " + std::to_string (idx[2]) + " is out of range (" +
                                        std::to_string (vn.size ()) + " normals so far)");
          if (static_cast<std::size_t> (v) < vertex_normal.size () && vertex_normal[v] < 0)
            vertex_normal[v] = n;
        }
      }
      if (face.vertices.size () < 3)
        throw InputError (path, where () + "a face needs at least 3 corners");
      polygons.push_back (face);
    }
  }
  if (in.bad ())
    throw InputError (path, "read error");
  // Positive indices may name vertices defined later in the file: checked at the end.
  for (const auto& f : polygons)
    for (const auto v : f.vertices)
      if (static_cast<std::size_t> (v) >= raw.positions.size ())
        throw InputError (path, "a face refers to vertex " + std::to_string (v + 1) + " beyond the " +
                                    std::to_string (raw.positions.size ()) + " vertices");
  const bool all_named = !raw.positions.empty () && std::all_of (vertex_normal.begin (), vertex_normal.end (),
                                                                 [] (long long n) { return n >= 0; });
  if (all_named) {
    raw.normals.resize (raw.positions.size ());
    for (std::size_t i = 0; i < raw.positions.size (); ++i)
      raw.normals[i] = vn[vertex_normal[i]];
  }
  else if (!vn.empty () && vn.size () == raw.positions.size () &&
           std::none_of (vertex_normal.begin (), vertex_normal.end (), [] (long long n) { return n >= 0; }))
    raw.normals = vn;
  raw.width = static_cast<std::uint32_t> (raw.positions.size ());
  raw.height = 1;
}

void
readXyzText (const std::string& path, RawPoints& raw)
{
  std::ifstream in (path, std::ios::binary);
  if (!in)
    throw InputError (path, "cannot open the file for reading");
  std::string line;
  std::vector<std::string> toks;
  std::vector<double> vals;
  bool first = true, six_all = true, unit_all = true;
  std::vector<Eigen::Vector3f> normals;
  for (std::size_t lineno = 1; std::getline (in, line); ++lineno) {
    if (parseXyzLine (line, first, toks, vals, path, lineno) != XyzLine::Point)
      continue;
    raw.positions.emplace_back (vals[0], vals[1], vals[2]);
    if (toks.size () != 6)
      six_all = false;
    if (six_all) {
      const Eigen::Vector3d n (vals[3], vals[4], vals[5]);
      const double len = n.norm ();
      if (!(std::abs (len - 1.0) <= 0.1))
        unit_all = false;
      normals.push_back (n.cast<float> ());
    }
  }
  if (in.bad ())
    throw InputError (path, "read error");
  if (six_all && unit_all && !raw.positions.empty ())
    raw.normals.swap (normals);
  raw.width = static_cast<std::uint32_t> (raw.positions.size ());
  raw.height = 1;
}

/** Positions (and normals) out of a blob, in double, whatever the fields' types; PCL's
  * fromPCLPointCloud2 would leave a double x uninitialised (no field match). */
void
blobToRaw (const std::string& path, const pcl::PCLPointCloud2& blob, RawPoints& raw)
{
  const pcl::PCLPointField *fx = blobField (blob, "x"), *fy = blobField (blob, "y"), *fz = blobField (blob, "z");
  if (!fx || !fy || !fz)
    throw InputError (path, "the file has no x, y, z point fields");
  const std::size_t n = static_cast<std::size_t> (blob.width) * blob.height;
  const auto fits = [&] (const pcl::PCLPointField* f) {
    const std::size_t size = pcl::getFieldSize (f->datatype);
    return size > 0 && f->offset + size <= blob.point_step;
  };
  if (!fits (fx) || !fits (fy) || !fits (fz) ||
      (n > 0 && (blob.height - 1) * rowStep (blob) + static_cast<std::size_t> (blob.width) * blob.point_step >
                    blob.data.size ()))
    throw InputError (path, "corrupt point data (fields or rows beyond the data)");
  raw.positions.resize (n);
  for (std::size_t i = 0; i < n; ++i)
    raw.positions[i] =
        Eigen::Vector3d (blobFieldValue (blob, *fx, i), blobFieldValue (blob, *fy, i), blobFieldValue (blob, *fz, i));
  const pcl::PCLPointField *nx = blobField (blob, "normal_x"), *ny = blobField (blob, "normal_y"),
                           *nz = blobField (blob, "normal_z");
  if (nx && ny && nz && fits (nx) && fits (ny) && fits (nz)) {
    raw.normals.resize (n);
    for (std::size_t i = 0; i < n; ++i)
      raw.normals[i] =
          Eigen::Vector3d (blobFieldValue (blob, *nx, i), blobFieldValue (blob, *ny, i), blobFieldValue (blob, *nz, i))
              .cast<float> ();
  }
  raw.width = blob.width;
  raw.height = blob.height;
}

/** The recentring rule of LoadedCloud::offset, on the bounding box of the bulk of the
  * points: those within 10 times the 98th-percentile distance of the coordinate-wise
  * median. A single far outlier (a facade with one point 10^9 away) must not move the
  * offset to the middle of nowhere, where float cannot tell the facade's points apart;
  * without such outliers this is the whole cloud's bounding box. */
Eigen::Vector3d
recentringOffset (const std::vector<Eigen::Vector3d>& positions)
{
  std::vector<std::size_t> finite;
  finite.reserve (positions.size ());
  for (std::size_t i = 0; i < positions.size (); ++i)
    if (positions[i].allFinite ())
      finite.push_back (i);
  if (finite.empty ())
    return Eigen::Vector3d::Zero ();
  std::vector<double> v (finite.size ());
  Eigen::Vector3d median;
  for (int d = 0; d < 3; ++d) {
    for (std::size_t i = 0; i < finite.size (); ++i)
      v[i] = positions[finite[i]][d];
    median[d] = upperMedian (v);
  }
  for (std::size_t i = 0; i < finite.size (); ++i)
    v[i] = (positions[finite[i]] - median).norm ();
  std::vector<double> sorted = v;
  const double limit = 10.0 * nthSmallest (sorted, std::min (sorted.size () - 1, sorted.size () * 98 / 100));
  Eigen::Vector3d lo = Eigen::Vector3d::Constant (std::numeric_limits<double>::infinity ());
  Eigen::Vector3d hi = -lo;
  for (std::size_t i = 0; i < finite.size (); ++i)
    if (v[i] <= limit) {
      lo = lo.cwiseMin (positions[finite[i]]);
      hi = hi.cwiseMax (positions[finite[i]]);
    }
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const double extent = (hi - lo).maxCoeff ();
  const double far = centre.cwiseAbs ().maxCoeff ();
  if (far > 1e4 || far > 1e3 * extent)
    return centre;
  return Eigen::Vector3d::Zero ();
}
} // namespace

double
blobFieldValue (const pcl::PCLPointCloud2& blob, const pcl::PCLPointField& f, std::size_t i)
{
  const std::size_t row = blob.width ? i / blob.width : 0, col = blob.width ? i % blob.width : i;
  const std::uint8_t* p = blob.data.data () + row * rowStep (blob) + col * blob.point_step + f.offset;
  switch (f.datatype) {
  case pcl::PCLPointField::INT8: {
    std::int8_t v;
    std::memcpy (&v, p, 1);
    return v;
  }
  case pcl::PCLPointField::UINT8: {
    std::uint8_t v;
    std::memcpy (&v, p, 1);
    return v;
  }
  case pcl::PCLPointField::INT16: {
    std::int16_t v;
    std::memcpy (&v, p, 2);
    return v;
  }
  case pcl::PCLPointField::UINT16: {
    std::uint16_t v;
    std::memcpy (&v, p, 2);
    return v;
  }
  case pcl::PCLPointField::INT32: {
    std::int32_t v;
    std::memcpy (&v, p, 4);
    return v;
  }
  case pcl::PCLPointField::UINT32: {
    std::uint32_t v;
    std::memcpy (&v, p, 4);
    return v;
  }
  case pcl::PCLPointField::FLOAT32: {
    float v;
    std::memcpy (&v, p, 4);
    return v;
  }
  case pcl::PCLPointField::FLOAT64: {
    double v;
    std::memcpy (&v, p, 8);
    return v;
  }
  default:
    return std::numeric_limits<double>::quiet_NaN ();
  }
}

const pcl::PCLPointField*
blobField (const pcl::PCLPointCloud2& blob, const std::string& name)
{
  const int i = pcl::getFieldIndex (blob, name);
  return i < 0 ? nullptr : &blob.fields[static_cast<std::size_t> (i)];
}

namespace
{
/** Refuse what is not a regular file before opening it: a FIFO without a writer would
  * block forever and a device (/dev/zero) never ends. Symlinks are followed. */
void
checkInputFile (const std::string& path)
{
  if (path.empty ())
    throw InputError ("''", "an empty file name");
  std::error_code ec;
  const fs::file_status st = fs::status (path, ec);
  if (st.type () == fs::file_type::not_found || st.type () == fs::file_type::none) {
    if (fs::is_symlink (fs::symlink_status (path, ec)))
      throw InputError (path, "a dangling or looping symbolic link");
    throw InputError (path, "no such file");
  }
  if (st.type () == fs::file_type::directory)
    throw InputError (path, "is a directory, not a point cloud file");
  if (st.type () != fs::file_type::regular) {
    const char* kind = st.type () == fs::file_type::fifo        ? "a FIFO"
                       : st.type () == fs::file_type::character ? "a character device"
                       : st.type () == fs::file_type::block     ? "a block device"
                       : st.type () == fs::file_type::socket    ? "a socket"
                                                                : "not a regular file";
    throw InputError (path, std::string ("not a regular file (") + kind + ")");
  }
  std::ifstream probe (path, std::ios::binary);
  if (!probe)
    throw InputError (path, "cannot open the file for reading");
  if (probe.peek () == std::ifstream::traits_type::eof ())
    throw InputError (path, "the file is empty (0 bytes)");
}

/** A file's points in double, by its extension (faces for meshes). */
void
readRaw (const std::string& path, RawPoints& raw, std::vector<pcl::Vertices>& polygons)
{
  checkInputFile (path);
  const std::string ext = lowerExtension (path);
  if (isXyzExtension (ext))
    readXyzText (path, raw);
  else if (ext == ".obj")
    readObjText (path, raw, polygons);
  else {
    pcl::PCLPointCloud2 blob;
    readBlob (path, ext, blob, polygons, raw.origin);
    blobToRaw (path, blob, raw);
  }
}

/** Outputs hold single-precision coordinates and the analysis works in float: a finite
  * file coordinate beyond float's range would be written back as inf, and an extent
  * whose square overflows float makes every distance infinite (a cloud scaled by 1e30
  * found nothing at all). Both are errors that say what to do, not silent garbage. The
  * smallest extent needs no bound of its own: checkDegenerate refuses a cloud that
  * collapses in float. */
void
checkCoordinateRange (const std::string& path, const std::vector<Eigen::Vector3d>& positions,
                      const Eigen::Vector3d& offset)
{
  constexpr double kFloatMax = static_cast<double> (std::numeric_limits<float>::max ());
  constexpr double kMaxExtent = 1e15;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant (std::numeric_limits<double>::infinity ()), hi = -lo;
  for (std::size_t i = 0; i < positions.size (); ++i) {
    const Eigen::Vector3d& p = positions[i];
    if (!p.allFinite ())
      continue;
    if (p.cwiseAbs ().maxCoeff () > kFloatMax) {
      std::ostringstream msg;
      msg << "point " << i + 1 << " has a coordinate of " << p.cwiseAbs ().maxCoeff ()
          << ", beyond single precision (3.4e38), in which outputs are written";
      throw InputError (path, msg.str ());
    }
    lo = lo.cwiseMin (p - offset);
    hi = hi.cwiseMax (p - offset);
  }
  if (lo.allFinite () && (hi - lo).maxCoeff () > kMaxExtent) {
    std::ostringstream msg;
    msg << "the points span " << (hi - lo).maxCoeff () << " units, more than the " << kMaxExtent
        << " that single-precision analysis can measure distances over; rescale the coordinates";
    throw InputError (path, msg.str ());
  }
}

/** Spread the bits of a 21-bit integer three apart (for a 63-bit Morton code). */
std::uint64_t
spreadBits (std::uint64_t v)
{
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffULL;
  v = (v | v << 16) & 0x1f0000ff0000ffULL;
  v = (v | v << 8) & 0x100f00f00f00f00fULL;
  v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
  v = (v | v << 2) & 0x1249249249249249ULL;
  return v;
}

/** The file rows of the finite points in a canonical order that depends on the
  * positions alone: Morton (Z-order) code on a 2^10 grid over the bounding box, then the
  * exact coordinates, then the row for exact duplicates. Every stage's greedy choices
  * (region growing, tie breaks between equal distances, seeds) follow point order, so a
  * permuted file gave different groups on noisy scans; in this order a permutation of
  * the file changes nothing but the order of duplicate points. Z-order also keeps
  * neighbours close in memory, which the k-d tree searches of every stage profit from. */
std::vector<std::size_t>
canonicalOrder (const std::vector<Eigen::Vector3d>& positions, const std::vector<std::size_t>& rows)
{
  Eigen::Vector3d lo = Eigen::Vector3d::Constant (std::numeric_limits<double>::infinity ()), hi = -lo;
  for (const std::size_t r : rows) {
    lo = lo.cwiseMin (positions[r]);
    hi = hi.cwiseMax (positions[r]);
  }
  const double extent = std::max ((hi - lo).maxCoeff (), std::numeric_limits<double>::min ());
  // 2^10 cells a side: fine enough that a cell holds few points (locality), coarse
  // enough that the rounding of a recentred or re-exported copy of the file (1e-6 of the
  // extent) rarely moves a point to another cell, so the copy gets nearly the same order.
  const double cells = static_cast<double> ((1u << 10) - 1);
  std::vector<std::pair<std::uint64_t, std::size_t>> keyed (rows.size ());
  for (std::size_t i = 0; i < rows.size (); ++i) {
    const Eigen::Vector3d q = ((positions[rows[i]] - lo) / extent * cells).cwiseMax (0.0).cwiseMin (cells);
    keyed[i] = {spreadBits (static_cast<std::uint64_t> (q[0])) | spreadBits (static_cast<std::uint64_t> (q[1])) << 1 |
                    spreadBits (static_cast<std::uint64_t> (q[2])) << 2,
                rows[i]};
  }
  std::sort (keyed.begin (), keyed.end (), [&] (const auto& a, const auto& b) {
    if (a.first != b.first)
      return a.first < b.first;
    const Eigen::Vector3d &pa = positions[a.second], &pb = positions[b.second];
    for (int d = 0; d < 3; ++d)
      if (pa[d] != pb[d])
        return pa[d] < pb[d];
    return a.second < b.second;
  });
  std::vector<std::size_t> order (rows.size ());
  for (std::size_t i = 0; i < rows.size (); ++i)
    order[i] = keyed[i].second;
  return order;
}
} // namespace

LoadedCloud
loadCloud (const std::string& path, const LoadOptions& options)
{
  LoadedCloud out;
  RawPoints raw;
  readRaw (path, raw, out.polygons);
  const bool file_normals = !raw.normals.empty ();
  const bool organized = raw.height > 1;
  out.num_input_points = raw.positions.size ();

  // Recentre georeferenced coordinates, in double, before the cast to float.
  out.offset = recentringOffset (raw.positions);
  checkCoordinateRange (path, raw.positions, out.offset);
  Eigen::Vector4f origin = raw.origin;
  origin.head<3> () = (raw.origin.head<3> ().cast<double> () - out.offset).cast<float> ();

  // Keep finite points, remembering where each came from.
  std::vector<std::size_t> kept_rows;
  kept_rows.reserve (raw.positions.size ());
  for (std::size_t i = 0; i < raw.positions.size (); ++i) {
    const Eigen::Vector3f pos = (raw.positions[i] - out.offset).cast<float> ();
    if (raw.positions[i].allFinite () && pos.allFinite ())
      kept_rows.push_back (i);
  }
  out.num_dropped = raw.positions.size () - kept_rows.size ();
  // An organized cloud (a range image) keeps its grid order, which is its meaning; any
  // other cloud is put in the canonical order so results do not depend on the file's.
  const bool keep_grid = out.num_dropped == 0 && organized;
  if (!keep_grid)
    kept_rows = canonicalOrder (raw.positions, kept_rows);

  out.cloud.reset (new pcl::PointCloud<pcl::PointNormal>);
  out.cloud->reserve (kept_rows.size ());
  out.input_index = kept_rows;
  std::vector<int> new_index (raw.positions.size (), -1);
  bool normals_ok = file_normals;
  for (const std::size_t i : kept_rows) {
    new_index[i] = static_cast<int> (out.cloud->size ());
    pcl::PointNormal q;
    q.getVector3fMap () = (raw.positions[i] - out.offset).cast<float> ();
    q.normal_x = q.normal_y = q.normal_z = q.curvature = 0.0f;
    if (file_normals) {
      const Eigen::Vector3f nn = raw.normals[i];
      const float len = nn.norm ();
      if (!std::isfinite (len) || len < 1e-6f)
        normals_ok = false;
      else
        q.getNormalVector3fMap () = nn / len;
    }
    out.cloud->push_back (q);
  }
  // An organized cloud stays organized only without drops; the analysis needs no grid.
  if (keep_grid) {
    out.cloud->width = raw.width;
    out.cloud->height = raw.height;
  }
  out.cloud->is_dense = true;

  // Faces on dropped points are removed; the rest are renumbered.
  if (!out.polygons.empty ()) {
    std::vector<pcl::Vertices> kept;
    kept.reserve (out.polygons.size ());
    for (const auto& f : out.polygons) {
      pcl::Vertices g;
      bool ok = true;
      for (const auto v : f.vertices) {
        if (static_cast<std::size_t> (v) >= new_index.size ())
          throw InputError (path, "a face refers to vertex " + std::to_string (v) + " beyond the " +
                                      std::to_string (new_index.size ()) + " vertices");
        if (new_index[v] < 0) {
          ok = false;
          break;
        }
        g.vertices.push_back (new_index[v]);
      }
      if (ok)
        kept.push_back (g);
    }
    out.polygons.swap (kept);
  }

  checkDegenerate (*out.cloud, path, std::max<std::size_t> (options.min_points, options.normal_k + 1));

  out.normals_from_file = normals_ok && !options.recompute_normals;
  if (!out.normals_from_file) {
    // A range image (organized cloud) is oriented toward its sensor origin.
    const float nan = std::numeric_limits<float>::quiet_NaN ();
    estimateNormals (*out.cloud, options.normal_k, options.threads,
                     organized ? origin : Eigen::Vector4f (nan, nan, nan, 0.0f));
  }
  out.scale = computeScale (*out.cloud);
  return out;
}

} // namespace pcl_subsym

namespace pcl_subsym
{

pcl::PCLPointCloud2
loadFileRows (const std::string& path)
{
  checkInputFile (path);
  const std::string ext = lowerExtension (path);
  pcl::PCLPointCloud2 blob;
  if (!isXyzExtension (ext) && ext != ".obj") {
    std::vector<pcl::Vertices> polygons;
    Eigen::Vector4f origin;
    readBlob (path, ext, blob, polygons, origin);
    return blob;
  }
  // Text formats: x y z in double, so georeferenced coordinates keep their digits in
  // the outputs that carry the rows through, and normals when loadCloud takes them.
  RawPoints raw;
  std::vector<pcl::Vertices> polygons;
  if (ext == ".obj")
    readObjText (path, raw, polygons);
  else
    readXyzText (path, raw);
  checkCoordinateRange (path, raw.positions, recentringOffset (raw.positions));
  const bool normals = !raw.normals.empty ();
  const char* names[] = {"x", "y", "z", "normal_x", "normal_y", "normal_z"};
  for (int f = 0; f < (normals ? 6 : 3); ++f) {
    pcl::PCLPointField field;
    field.name = names[f];
    field.offset = f < 3 ? 8 * f : 24 + 4 * (f - 3);
    field.datatype = f < 3 ? pcl::PCLPointField::FLOAT64 : pcl::PCLPointField::FLOAT32;
    field.count = 1;
    blob.fields.push_back (field);
  }
  blob.point_step = normals ? 36 : 24;
  blob.width = static_cast<std::uint32_t> (raw.positions.size ());
  blob.height = 1;
  blob.row_step = blob.point_step * blob.width;
  blob.is_dense = false;
  blob.data.resize (static_cast<std::size_t> (blob.row_step));
  for (std::size_t i = 0; i < raw.positions.size (); ++i) {
    std::uint8_t* row = blob.data.data () + i * blob.point_step;
    std::memcpy (row, raw.positions[i].data (), 24);
    if (normals)
      std::memcpy (row + 24, raw.normals[i].data (), 12);
  }
  return blob;
}

} // namespace pcl_subsym
