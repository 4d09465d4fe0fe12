#include <pcl_subsym/io/point_stream.h>

#include "format_detail.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <sstream>

namespace fs = std::filesystem;

namespace pcl_subsym
{

using namespace detail;

namespace
{
constexpr std::size_t kBufferBytes = std::size_t (4) << 20;

/** A binary value of type (F|I|U, size) at p as a double; swapped when big_endian. */
double
decodeValue (const char* p, char type, std::size_t size, bool big_endian)
{
  unsigned char b[8];
  std::memcpy (b, p, size);
  if (big_endian)
    std::reverse (b, b + size);
  switch (type) {
  case 'F':
    if (size == 4) {
      float f;
      std::memcpy (&f, b, 4);
      return f;
    }
    else {
      double d;
      std::memcpy (&d, b, 8);
      return d;
    }
  case 'I':
    if (size == 1)
      return static_cast<std::int8_t> (b[0]);
    if (size == 2) {
      std::int16_t v;
      std::memcpy (&v, b, 2);
      return v;
    }
    if (size == 4) {
      std::int32_t v;
      std::memcpy (&v, b, 4);
      return v;
    }
    {
      std::int64_t v;
      std::memcpy (&v, b, 8);
      return static_cast<double> (v);
    }
  default:
    if (size == 1)
      return b[0];
    if (size == 2) {
      std::uint16_t v;
      std::memcpy (&v, b, 2);
      return v;
    }
    if (size == 4) {
      std::uint32_t v;
      std::memcpy (&v, b, 4);
      return v;
    }
    {
      std::uint64_t v;
      std::memcpy (&v, b, 8);
      return static_cast<double> (v);
    }
  }
}

/** A PLY scalar type as (F|I|U, size); size 0 for an unknown name. */
std::pair<char, std::size_t>
plyType (const std::string& t)
{
  if (t == "char" || t == "int8")
    return {'I', 1};
  if (t == "uchar" || t == "uint8")
    return {'U', 1};
  if (t == "short" || t == "int16")
    return {'I', 2};
  if (t == "ushort" || t == "uint16")
    return {'U', 2};
  if (t == "int" || t == "int32")
    return {'I', 4};
  if (t == "uint" || t == "uint32")
    return {'U', 4};
  if (t == "float" || t == "float32")
    return {'F', 4};
  if (t == "double" || t == "float64")
    return {'F', 8};
  return {'F', 0};
}

template <typename T>
void
put (std::string& s, std::size_t at, T v)
{
  std::memcpy (&s[at], &v, sizeof v); // LAS is little-endian, like every host we build on
}

// LAS header field offsets (the same in every version that has them).
constexpr std::size_t kLegacyCount = 107, kLegacyByReturn = 111, kBounds = 179, kEvlrStart = 235, kNumEvlrs = 243,
                      kCount64 = 247, kByReturn64 = 255;
} // namespace

PointRecordStream::PointRecordStream (const std::string& path) : path_ (path)
{
  const std::string ext = lowerExtension (path);
  std::error_code ec;
  if (!fs::exists (path, ec))
    throw InputError (path, "no such file");
  if (!fs::is_regular_file (path, ec))
    throw InputError (path, "not a regular file");
  if (ext == ".pcd") {
    format_ = "pcd";
    extension_ = ".pcd";
    in_.open (path, std::ios::binary);
    if (!in_)
      throw InputError (path, "cannot open the file for reading");
    const PcdHeader h = readPcdHeader (in_, path);
    if (h.data == "binary_compressed")
      throw InputError (path, "a binary_compressed PCD is one compressed block and cannot be read piecewise; "
                              "convert it first (pcl_convert_pcd_ascii_binary FILE OUT.pcd 1)");
    if (h.data != "ascii" && h.data != "binary")
      throw InputError (path, "not a valid PCD file (DATA " + h.data.substr (0, 40) + ")");
    text_ = h.data == "ascii";
    body_ = h.body;
    body_lines_ = h.header_lines;
    announced_ = h.points;
    record_size_ = h.point_bytes;
    values_ = h.point_values;
    bool found[3] = {false, false, false};
    std::size_t byte = 0, value = 0;
    for (std::size_t f = 0; f < h.names.size (); ++f) {
      // The types the whole-file reader takes (PCL's: no 64-bit integers, no 1- or 2-byte floats).
      const char t = h.types[f][0];
      const std::size_t z = h.sizes[f];
      if (!((t == 'F' && (z == 4 || z == 8)) || ((t == 'I' || t == 'U') && (z == 1 || z == 2 || z == 4))))
        throw InputError (path, "not a valid PCD file (field '" + h.names[f].substr (0, 40) + "' of type " +
                                    h.types[f] + " and size " + std::to_string (z) + ")");
      for (int a = 0; a < 3; ++a)
        if (h.names[f] == std::string (1, "xyz"[a])) {
          if (h.counts[f] != 1)
            throw InputError (path,
                              "field " + h.names[f] + " has COUNT " + std::to_string (h.counts[f]) + " (1 expected)");
          coord_[a].offset = text_ ? value : byte;
          coord_[a].type = h.types[f][0];
          coord_[a].size = h.sizes[f];
          found[a] = true;
        }
      byte += h.sizes[f] * h.counts[f];
      value += h.counts[f];
    }
    if (!found[0] || !found[1] || !found[2])
      throw InputError (path, "has no x, y and z fields");
    const auto join = [] (const std::string& key, const auto& v) {
      std::ostringstream s;
      s << key;
      for (const auto& x : v)
        s << ' ' << x;
      return s.str ();
    };
    pcd_fields_ = {join ("FIELDS", h.names), join ("SIZE", h.sizes), join ("TYPE", h.types), join ("COUNT", h.counts)};
    std::ostringstream vp;
    vp.precision (17);
    vp << "VIEWPOINT";
    for (double v : h.viewpoint)
      vp << ' ' << v;
    pcd_fields_.push_back (vp.str ());
    pcd_data_ = h.data;
  }
  else if (ext == ".ply") {
    format_ = "ply";
    extension_ = ".ply";
    in_.open (path, std::ios::binary);
    if (!in_)
      throw InputError (path, "cannot open the file for reading");
    const PlyHeader h = readPlyHeader (in_, path);
    if (h.elements.empty () || h.elements.front ().name != "vertex")
      throw InputError (path, "the PLY file's first element is not 'vertex' (it cannot be read vertex by vertex)");
    const PlyElement& v = h.elements.front ();
    if (!v.fixed)
      throw InputError (path, "the PLY vertices have list properties (they cannot be read vertex by vertex)");
    text_ = h.format == "ascii";
    big_endian_ = h.format == "binary_big_endian";
    ply_format_ = h.format;
    body_ = h.body;
    body_lines_ = h.lines;
    announced_ = v.count;
    record_size_ = v.min_bytes;
    values_ = v.properties;
    ply_properties_ = v.lines;
    bool found[3] = {false, false, false};
    std::size_t byte = 0;
    for (std::size_t p = 0; p < v.names.size (); ++p) {
      for (int a = 0; a < 3; ++a)
        if (v.names[p] == std::string (1, "xyz"[a])) {
          const auto t = plyType (v.types[p]);
          coord_[a].offset = text_ ? p : byte;
          coord_[a].type = t.first;
          coord_[a].size = t.second;
          found[a] = true;
        }
      byte += v.layout[p].first;
    }
    if (!found[0] || !found[1] || !found[2])
      throw InputError (path, "the PLY vertices have no x, y and z properties");
  }
  else if (ext == ".las") {
    format_ = "las";
    extension_ = ".las";
    const LasHeader h = readLasHeader (in_, path);
    body_ = h.offset_to_points;
    announced_ = h.count;
    record_size_ = h.record_length;
    las_format_ = h.format;
    las_minor_ = h.minor;
    for (int a = 0; a < 3; ++a) {
      scale_[a] = h.scale[a];
      offset_[a] = h.offset[a];
    }
    las_header_.resize (h.offset_to_points);
    in_.clear ();
    in_.seekg (0);
    if (!in_.read (&las_header_[0], static_cast<std::streamsize> (las_header_.size ())))
      throw InputError (path, "cannot read the LAS header");
  }
  else if (ext == ".xyz" || ext == ".txt" || ext == ".pts" || ext == ".asc") {
    format_ = "xyz";
    extension_ = ext;
    text_ = true;
    in_.open (path, std::ios::binary);
    if (!in_)
      throw InputError (path, "cannot open the file for reading");
  }
  else if (ext == ".laz")
    throw InputError (path, "LAZ (compressed LAS) is not supported; decompress it first (laszip -i FILE -o FILE.las, "
                            "or pdal translate FILE FILE.las)");
  else
    throw InputError (path, "unknown or unstreamable file extension '" + ext +
                                "' (expected .pcd, .ply, .las, .xyz, .txt, .pts or .asc)");

  if (!text_) {
    // Division, not multiplication: a hostile count cannot wrap.
    in_.clear ();
    in_.seekg (0, std::ios::end);
    const std::uint64_t size = static_cast<std::uint64_t> (std::max<std::streamoff> (in_.tellg (), 0));
    const std::uint64_t available = size > static_cast<std::uint64_t> (body_) ? (size - body_) / record_size_ : 0;
    if (record_size_ == 0 || announced_ > available)
      throw InputError (path, "truncated " + format_ + " data (the header announces " + std::to_string (announced_) +
                                  " points, the file holds " + std::to_string (available) + ")");
    buffer_.resize (std::max<std::size_t> (record_size_, kBufferBytes / record_size_ * record_size_));
  }
  rewind ();
}

PointRecordStream::~PointRecordStream () = default;

void
PointRecordStream::rewind ()
{
  in_.clear ();
  in_.seekg (body_);
  row_ = 0;
  lineno_ = body_lines_;
  buffer_pos_ = buffer_end_ = 0;
  xyz_first_ = true;
}

bool
PointRecordStream::next (Eigen::Vector3d& xyz, std::string_view& record)
{
  return text_ ? nextText (xyz, record) : nextBinary (xyz, record);
}

bool
PointRecordStream::nextBinary (Eigen::Vector3d& xyz, std::string_view& record)
{
  if (row_ >= announced_)
    return false;
  if (buffer_pos_ == buffer_end_) {
    const std::uint64_t left = (announced_ - row_) * record_size_;
    const std::size_t want = static_cast<std::size_t> (std::min<std::uint64_t> (left, buffer_.size ()));
    if (!in_.read (buffer_.data (), static_cast<std::streamsize> (want)))
      throw InputError (path_, "read error at point " + std::to_string (row_));
    buffer_pos_ = 0;
    buffer_end_ = want;
  }
  const char* p = buffer_.data () + buffer_pos_;
  record = std::string_view (p, record_size_);
  buffer_pos_ += record_size_;
  ++row_;
  if (format_ == "las") {
    for (int a = 0; a < 3; ++a) {
      std::int32_t v;
      std::memcpy (&v, p + 4 * a, 4);
      xyz[a] = v * scale_[a] + offset_[a];
    }
    return true;
  }
  for (int a = 0; a < 3; ++a)
    xyz[a] = decodeValue (p + coord_[a].offset, coord_[a].type, coord_[a].size, big_endian_);
  return true;
}

bool
PointRecordStream::nextText (Eigen::Vector3d& xyz, std::string_view& record)
{
  if (format_ != "xyz" && row_ >= announced_) {
    // PCD: a further row of numbers is an error (PLY: the next elements follow).
    if (format_ == "pcd")
      while (std::getline (in_, line_)) {
        ++lineno_;
        std::string bad;
        if (countNumbers (line_, bad) != 0)
          throw InputError (path_, "line " + std::to_string (lineno_) + ": more rows than the header's POINTS " +
                                       std::to_string (announced_));
      }
    return false;
  }
  std::vector<double> values;
  std::vector<std::string> toks;
  while (std::getline (in_, line_)) {
    ++lineno_;
    const bool last = in_.eof ();
    if (!line_.empty () && line_.back () == '\r')
      line_.pop_back ();
    if (format_ == "xyz") {
      const XyzLine kind = parseXyzLine (line_, xyz_first_, toks, values, path_, lineno_);
      if (kind == XyzLine::Header)
        xyz_header_ = line_ + "\n"; // the header of every file of these records
      if (kind != XyzLine::Point)
        continue;
      xyz = Eigen::Vector3d (values[0], values[1], values[2]);
    }
    else {
      std::string bad;
      const long n = countNumbers (line_, bad, &values);
      if (n == 0)
        continue;
      if (n < 0)
        throw InputError (path_, "line " + std::to_string (lineno_) + ": '" + bad + "' is not a number");
      const std::size_t got = static_cast<std::size_t> (n);
      if (format_ == "pcd" ? got != values_ : got < values_)
        throw InputError (path_, "line " + std::to_string (lineno_) + ": " + std::to_string (n) +
                                     " values, the header's fields take " + std::to_string (values_) +
                                     (last ? " (the file ends here)" : ""));
      for (int a = 0; a < 3; ++a)
        xyz[a] = values[coord_[a].offset];
    }
    line_ += '\n';
    record = std::string_view (line_);
    ++row_;
    if (format_ == "xyz")
      announced_ = std::max (announced_, row_);
    return true;
  }
  if (in_.bad ())
    throw InputError (path_, "read error");
  if (format_ != "xyz" && row_ < announced_)
    throw InputError (path_, "truncated " + format_ + " data (the header announces " + std::to_string (announced_) +
                                 " points, found " + std::to_string (row_) + ")");
  return false;
}

void
PointRecordStream::accumulate (RecordStats& stats, const Eigen::Vector3d& xyz, std::string_view record) const
{
  ++stats.count;
  if (xyz.allFinite ()) {
    stats.min = stats.min.cwiseMin (xyz);
    stats.max = stats.max.cwiseMax (xyz);
  }
  if (format_ == "las" && record.size () > 14) {
    const unsigned bits = static_cast<unsigned char> (record[14]);
    const unsigned r = las_format_ <= 5 ? (bits & 0x7) : (bits & 0xf);
    if (r >= 1 && r <= 15)
      ++stats.by_return[r - 1];
  }
}

std::string
PointRecordStream::header (const RecordStats& stats) const
{
  const std::string n = std::to_string (stats.count);
  if (format_ == "pcd") {
    std::string h = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n";
    for (std::size_t i = 0; i < 4; ++i)
      h += pcd_fields_[i] + "\n";
    h += "WIDTH " + n + "\nHEIGHT 1\n" + pcd_fields_[4] + "\nPOINTS " + n + "\nDATA " + pcd_data_ + "\n";
    return h;
  }
  if (format_ == "ply") {
    std::string h = "ply\nformat " + ply_format_ + " 1.0\nelement vertex " + n + "\n";
    for (const auto& l : ply_properties_)
      h += l + "\n";
    return h + "end_header\n";
  }
  if (format_ == "las") {
    std::string h = las_header_;
    const bool legacy_fits = stats.count <= 0xffffffffull && !(las_minor_ == 4 && las_format_ > 5);
    put<std::uint32_t> (h, kLegacyCount, legacy_fits ? static_cast<std::uint32_t> (stats.count) : 0u);
    for (int r = 0; r < 5; ++r)
      put<std::uint32_t> (
          h, kLegacyByReturn + 4 * r,
          legacy_fits ? static_cast<std::uint32_t> (std::min<std::uint64_t> (stats.by_return[r], 0xffffffffull)) : 0u);
    for (int a = 0; a < 3; ++a) {
      const bool any = stats.count > 0;
      put<double> (h, kBounds + 16 * a, any ? stats.max[a] : 0.0);
      put<double> (h, kBounds + 16 * a + 8, any ? stats.min[a] : 0.0);
    }
    if (las_minor_ == 4) {
      put<std::uint64_t> (h, kEvlrStart, 0);
      put<std::uint32_t> (h, kNumEvlrs, 0);
      put<std::uint64_t> (h, kCount64, stats.count);
      for (int r = 0; r < 15; ++r)
        put<std::uint64_t> (h, kByReturn64 + 8 * r, stats.by_return[r]);
    }
    return h;
  }
  // A header of one integer is a .pts point count: the subset's own.
  if (!xyz_header_.empty () && xyz_header_.find_first_not_of ("0123456789 \t\r\n") == std::string::npos)
    return n + "\n";
  return xyz_header_;
}

} // namespace pcl_subsym
