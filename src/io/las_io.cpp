/*
 * LAS 1.0–1.4 reader and writer, point data formats 0–10.
 */
#include <pcl_subsym/io/las_io.h>

#include <pcl_subsym/io/cloud_io.h>

#include "format_detail.h"

#include <pcl/PCLPointField.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <vector>

namespace fs = std::filesystem;

namespace pcl_subsym
{

namespace
{
const char* const kLazMessage =
    "LAZ (compressed LAS) is not supported; decompress it first (laszip -i FILE -o FILE.las, "
    "or pdal translate FILE FILE.las)";

// Header field offsets, the same in every version that has them.
constexpr std::size_t kVersionMajor = 24, kVersionMinor = 25, kSystemId = 26, kSoftware = 58, kHeaderSize = 94,
                      kOffsetToPoints = 96, kNumVlrs = 100, kFormatId = 104, kRecordLength = 105, kLegacyCount = 107,
                      kLegacyByReturn = 111, kScale = 131, kOffset = 155, kBounds = 179, kWaveformStart = 227,
                      kEvlrStart = 235, kNumEvlrs = 243, kCount64 = 247, kByReturn64 = 255;

/** Smallest header of LAS 1.minor: 1.3 added the waveform data offset, 1.4 the extended
  * variable length records and the 64-bit point counts. */
std::size_t
minimumHeaderSize (int minor)
{
  return minor <= 2 ? 227 : minor == 3 ? 235 : 375;
}

/** Where a point format keeps what it has beyond the fields every format shares
  * (offsets into the record, -1 when absent) and its standard record length. */
struct RecordLayout
{
  std::size_t size;
  bool legacy; // formats 0–5: 20-byte core; 6–10: 30-byte core with GPS time
  int gps_time;
  int rgb;
  int nir;
};

RecordLayout
recordLayout (int format)
{
  // Formats 4, 5, 9 and 10 end with a 29-byte wave packet descriptor, counted in size.
  static const RecordLayout layouts[11] = {{20, true, -1, -1, -1},  {28, true, 20, -1, -1},  {26, true, -1, 20, -1},
                                           {34, true, 20, 28, -1},  {57, true, 20, -1, -1},  {63, true, 20, 28, -1},
                                           {30, false, 22, -1, -1}, {36, false, 22, 30, -1}, {38, false, 22, 30, 36},
                                           {59, false, 22, -1, -1}, {67, false, 22, 30, 36}};
  return layouts[format];
}

// Little-endian decoding, byte by byte, so it does not depend on the host's byte order
// or on alignment.
std::uint16_t
getU16 (const std::uint8_t* p)
{
  return static_cast<std::uint16_t> (p[0] | (p[1] << 8));
}

std::uint32_t
getU32 (const std::uint8_t* p)
{
  return static_cast<std::uint32_t> (p[0]) | (static_cast<std::uint32_t> (p[1]) << 8) |
         (static_cast<std::uint32_t> (p[2]) << 16) | (static_cast<std::uint32_t> (p[3]) << 24);
}

std::uint64_t
getU64 (const std::uint8_t* p)
{
  return static_cast<std::uint64_t> (getU32 (p)) | (static_cast<std::uint64_t> (getU32 (p + 4)) << 32);
}

std::int32_t
getI32 (const std::uint8_t* p)
{
  const std::uint32_t u = getU32 (p);
  std::int32_t v;
  std::memcpy (&v, &u, 4);
  return v;
}

std::int16_t
getI16 (const std::uint8_t* p)
{
  const std::uint16_t u = getU16 (p);
  std::int16_t v;
  std::memcpy (&v, &u, 2);
  return v;
}

double
getF64 (const std::uint8_t* p)
{
  const std::uint64_t u = getU64 (p);
  double v;
  std::memcpy (&v, &u, 8);
  return v;
}

std::int64_t
getI64 (const std::uint8_t* p)
{
  const std::uint64_t u = getU64 (p);
  std::int64_t v;
  std::memcpy (&v, &u, 8);
  return v;
}

float
getF32 (const std::uint8_t* p)
{
  const std::uint32_t u = getU32 (p);
  float v;
  std::memcpy (&v, &u, 4);
  return v;
}

void
putU16 (std::uint8_t* p, std::uint16_t v)
{
  p[0] = static_cast<std::uint8_t> (v);
  p[1] = static_cast<std::uint8_t> (v >> 8);
}

void
putU32 (std::uint8_t* p, std::uint32_t v)
{
  for (int b = 0; b < 4; ++b)
    p[b] = static_cast<std::uint8_t> (v >> (8 * b));
}

void
putU64 (std::uint8_t* p, std::uint64_t v)
{
  for (int b = 0; b < 8; ++b)
    p[b] = static_cast<std::uint8_t> (v >> (8 * b));
}

void
putI32 (std::uint8_t* p, std::int32_t v)
{
  std::uint32_t u;
  std::memcpy (&u, &v, 4);
  putU32 (p, u);
}

void
putI16 (std::uint8_t* p, std::int16_t v)
{
  std::uint16_t u;
  std::memcpy (&u, &v, 2);
  putU16 (p, u);
}

void
putF64 (std::uint8_t* p, double v)
{
  std::uint64_t u;
  std::memcpy (&u, &v, 8);
  putU64 (p, u);
}

/** Store a value in the blob at byte offset off of a row (host order, as PCL expects). */
template <typename T>
void
store (std::uint8_t* row, std::uint32_t off, T v)
{
  std::memcpy (row + off, &v, sizeof (T));
}

std::string
versionString (int major, int minor)
{
  return std::to_string (major) + "." + std::to_string (minor);
}

/** Offsets of the output fields in a blob row; those the format lacks stay unset. */
struct BlobLayout
{
  std::uint32_t x, y, z, intensity, return_number, number_of_returns, classification, scan_angle, user_data,
      point_source_id, gps_time = 0, red = 0, green = 0, blue = 0, nir = 0;
  std::uint32_t step = 0;
};

BlobLayout
makeBlobFields (const RecordLayout& rec, pcl::PCLPointCloud2& blob)
{
  BlobLayout l;
  auto add = [&] (const char* name, std::uint8_t type, std::uint32_t size) {
    pcl::PCLPointField f;
    f.name = name;
    f.offset = l.step;
    f.datatype = type;
    f.count = 1;
    blob.fields.push_back (f);
    l.step += size;
    return f.offset;
  };
  using F = pcl::PCLPointField;
  l.x = add ("x", F::FLOAT64, 8);
  l.y = add ("y", F::FLOAT64, 8);
  l.z = add ("z", F::FLOAT64, 8);
  l.intensity = add ("intensity", F::UINT16, 2);
  l.return_number = add ("return_number", F::UINT8, 1);
  l.number_of_returns = add ("number_of_returns", F::UINT8, 1);
  l.classification = add ("classification", F::UINT8, 1);
  l.scan_angle = add ("scan_angle", F::FLOAT32, 4);
  l.user_data = add ("user_data", F::UINT8, 1);
  l.point_source_id = add ("point_source_id", F::UINT16, 2);
  if (rec.gps_time >= 0)
    l.gps_time = add ("gps_time", F::FLOAT64, 8);
  if (rec.rgb >= 0) {
    l.red = add ("red", F::UINT16, 2);
    l.green = add ("green", F::UINT16, 2);
    l.blue = add ("blue", F::UINT16, 2);
  }
  if (rec.nir >= 0)
    l.nir = add ("nir", F::UINT16, 2);
  return l;
}

/** Decode one point record into one blob row. */
void
decodeRecord (const std::uint8_t* p, const RecordLayout& rec, const BlobLayout& l, const double scale[3],
              const double offset[3], std::uint8_t* row)
{
  store<double> (row, l.x, getI32 (p) * scale[0] + offset[0]);
  store<double> (row, l.y, getI32 (p + 4) * scale[1] + offset[1]);
  store<double> (row, l.z, getI32 (p + 8) * scale[2] + offset[2]);
  store<std::uint16_t> (row, l.intensity, getU16 (p + 12));
  if (rec.legacy) {
    store<std::uint8_t> (row, l.return_number, p[14] & 0x07);
    store<std::uint8_t> (row, l.number_of_returns, (p[14] >> 3) & 0x07);
    store<std::uint8_t> (row, l.classification, p[15] & 0x1f);
    store<float> (row, l.scan_angle, static_cast<float> (static_cast<std::int8_t> (p[16])));
    store<std::uint8_t> (row, l.user_data, p[17]);
    store<std::uint16_t> (row, l.point_source_id, getU16 (p + 18));
  }
  else {
    // p[15] holds the classification flags, scanner channel, scan direction and edge
    // of flight line, none of which the analysis uses.
    store<std::uint8_t> (row, l.return_number, p[14] & 0x0f);
    store<std::uint8_t> (row, l.number_of_returns, p[14] >> 4);
    store<std::uint8_t> (row, l.classification, p[16]);
    store<std::uint8_t> (row, l.user_data, p[17]);
    store<float> (row, l.scan_angle, static_cast<float> (getI16 (p + 18) * 0.006));
    store<std::uint16_t> (row, l.point_source_id, getU16 (p + 20));
  }
  if (rec.gps_time >= 0)
    store<double> (row, l.gps_time, getF64 (p + rec.gps_time));
  if (rec.rgb >= 0) {
    store<std::uint16_t> (row, l.red, getU16 (p + rec.rgb));
    store<std::uint16_t> (row, l.green, getU16 (p + rec.rgb + 2));
    store<std::uint16_t> (row, l.blue, getU16 (p + rec.rgb + 4));
  }
  if (rec.nir >= 0)
    store<std::uint16_t> (row, l.nir, getU16 (p + rec.nir));
}

std::string
fmtNumber (double v)
{
  char buf[64];
  std::snprintf (buf, sizeof (buf), "%.17g", v);
  return buf;
}

// Variable length records and the Extra Bytes record that describes the bytes a point
// record has beyond its format's standard fields.
constexpr std::size_t kVlrHeaderSize = 54, kVlrUserId = 2, kVlrRecordId = 18, kVlrLength = 20, kVlrDescription = 22;
constexpr std::size_t kDescriptorSize = 192, kDescType = 2, kDescOptions = 3, kDescName = 4, kDescScale = 112,
                      kDescOffset = 136;
constexpr std::size_t kDescNameSize = 32;
constexpr std::uint16_t kExtraBytesRecordId = 4;
constexpr std::uint8_t kOptionScale = 0x08, kOptionOffset = 0x10;
const char kLasfSpec[] = "LASF_Spec";

/** Sizes of the Extra Bytes data types 1–10 (uchar, char, ushort, short, ulong, long,
  * ulonglong, longlong, float, double), by type. */
const std::size_t kExtraTypeSize[11] = {0, 1, 1, 2, 2, 4, 4, 8, 8, 4, 8};

/** A fixed-size character field up to its first NUL. */
std::string
fixedString (const std::uint8_t* p, std::size_t size)
{
  std::size_t n = 0;
  while (n < size && p[n] != 0)
    ++n;
  return std::string (reinterpret_cast<const char*> (p), n);
}

/** One dimension of the Extra Bytes record read into a blob field. */
struct ExtraDimension
{
  std::size_t record_offset; // from the start of the point record
  int type;                  // 1–10
  bool scaled;               // raw * scale + offset, stored as FLOAT64
  double scale, offset;
  std::uint32_t blob_offset;
};

/** The value of an Extra Bytes dimension of type 1–10 at p, as a double. */
double
extraValue (const std::uint8_t* p, int type)
{
  switch (type) {
  case 1:
    return p[0];
  case 2:
    return static_cast<std::int8_t> (p[0]);
  case 3:
    return getU16 (p);
  case 4:
    return getI16 (p);
  case 5:
    return getU32 (p);
  case 6:
    return getI32 (p);
  case 7:
    return static_cast<double> (getU64 (p));
  case 8:
    return static_cast<double> (getI64 (p));
  case 9:
    return getF32 (p);
  default:
    return getF64 (p);
  }
}

/** PCL has no 64-bit integer fields (in 1.13): those, and scaled values, are FLOAT64. */
std::uint8_t
extraBlobType (int type, bool scaled)
{
  using F = pcl::PCLPointField;
  if (scaled)
    return F::FLOAT64;
  static const std::uint8_t types[11] = {0,        F::UINT8,   F::INT8,    F::UINT16,  F::INT16,  F::UINT32,
                                         F::INT32, F::FLOAT64, F::FLOAT64, F::FLOAT32, F::FLOAT64};
  return types[type];
}

std::uint32_t
blobTypeSize (std::uint8_t datatype)
{
  using F = pcl::PCLPointField;
  switch (datatype) {
  case F::INT8:
  case F::UINT8:
    return 1;
  case F::INT16:
  case F::UINT16:
    return 2;
  case F::INT32:
  case F::UINT32:
  case F::FLOAT32:
    return 4;
  case F::FLOAT64:
    return 8;
  default:
    return 0;
  }
}

/** Copy an Extra Bytes dimension of a point record into its blob field. */
void
decodeExtra (const std::uint8_t* record, const ExtraDimension& d, std::uint8_t* row)
{
  const std::uint8_t* q = record + d.record_offset;
  const std::uint32_t off = d.blob_offset;
  if (d.scaled) {
    store<double> (row, off, extraValue (q, d.type) * d.scale + d.offset);
    return;
  }
  switch (d.type) {
  case 1:
    store<std::uint8_t> (row, off, q[0]);
    break;
  case 2:
    store<std::int8_t> (row, off, static_cast<std::int8_t> (q[0]));
    break;
  case 3:
    store<std::uint16_t> (row, off, getU16 (q));
    break;
  case 4:
    store<std::int16_t> (row, off, getI16 (q));
    break;
  case 5:
    store<std::uint32_t> (row, off, getU32 (q));
    break;
  case 6:
    store<std::int32_t> (row, off, getI32 (q));
    break;
  case 9:
    store<float> (row, off, getF32 (q));
    break; // bit for bit: NaNs survive
  case 10:
    store<double> (row, off, getF64 (q));
    break; // likewise
  default:
    store<double> (row, off, extraValue (q, d.type));
    break;
  }
}

/** A descriptor's name as a blob field name: characters other than [A-Za-z0-9_] become
  * '_', an empty name becomes extra_<index>, and a name the blob already has gets the
  * first free suffix _2, _3, … */
std::string
extraFieldName (const std::string& raw, std::size_t index, const pcl::PCLPointCloud2& blob)
{
  std::string name = raw;
  for (char& c : name)
    if (!(std::isalnum (static_cast<unsigned char> (c)) || c == '_'))
      c = '_';
  if (name.empty ())
    name = "extra_" + std::to_string (index);
  const auto taken = [&] (const std::string& n) {
    return std::any_of (blob.fields.begin (), blob.fields.end (),
                        [&] (const pcl::PCLPointField& f) { return f.name == n; });
  };
  if (!taken (name))
    return name;
  for (std::size_t k = 2;; ++k)
    if (!taken (name + "_" + std::to_string (k)))
      return name + "_" + std::to_string (k);
}

/** Walk the variable length records between the header (header_size) and the point
  * data, checking each one's length against the bytes left before the point data, and
  * return the body of the Extra Bytes record (found tells whether there is one). */
std::vector<std::uint8_t>
readExtraBytesRecord (std::ifstream& in, const std::string& path, std::uint32_t header_size,
                      std::uint32_t offset_to_points, std::uint32_t num_vlrs, bool& found)
{
  found = false;
  std::vector<std::uint8_t> body;
  std::uint64_t pos = header_size;
  std::array<std::uint8_t, kVlrHeaderSize> v{};
  // Each record takes at least its header: a hostile count ends at the point data.
  for (std::uint32_t k = 0; k < num_vlrs; ++k) {
    const std::string which = "variable length record " + std::to_string (k + 1) + " of " + std::to_string (num_vlrs);
    if (offset_to_points - pos < kVlrHeaderSize)
      throw InputError (path, "truncated " + which + " (its " + std::to_string (kVlrHeaderSize) +
                                  "-byte header at byte " + std::to_string (pos) +
                                  " runs past the point data at byte " + std::to_string (offset_to_points) + ")");
    in.seekg (static_cast<std::streamoff> (pos), std::ios::beg);
    if (!in.read (reinterpret_cast<char*> (v.data ()), static_cast<std::streamsize> (v.size ())))
      throw InputError (path, "cannot read " + which);
    pos += kVlrHeaderSize;
    const std::uint16_t length = getU16 (&v[kVlrLength]);
    if (length > offset_to_points - pos)
      throw InputError (path, "invalid " + which + " (its " + std::to_string (length) + " bytes from byte " +
                                  std::to_string (pos) + " run past the point data at byte " +
                                  std::to_string (offset_to_points) + ")");
    if (fixedString (&v[kVlrUserId], 16) == kLasfSpec && getU16 (&v[kVlrRecordId]) == kExtraBytesRecordId) {
      if (found)
        throw InputError (path, "corrupt Extra Bytes record (the file has more than one)");
      found = true;
      body.resize (length);
      if (length > 0 && !in.read (reinterpret_cast<char*> (body.data ()), length))
        throw InputError (path, "cannot read the Extra Bytes record");
    }
    pos += length;
  }
  return body;
}

/** Add a blob field (after those already there, from byte step on) for each dimension
  * of type 1–10 that an Extra Bytes record body describes, and return where the
  * dimensions are. The dimensions follow the format's standard record in descriptor
  * order; undocumented (type 0) and deprecated array (types 11–30) ones take their
  * bytes but no field. */
std::vector<ExtraDimension>
extraDimensions (const std::string& path, const std::vector<std::uint8_t>& body, const RecordLayout& rec,
                 std::size_t record_length, pcl::PCLPointCloud2& blob, std::uint32_t& step)
{
  if (body.size () % kDescriptorSize != 0)
    throw InputError (path, "corrupt Extra Bytes record (its " + std::to_string (body.size ()) +
                                " bytes are not a whole number of " + std::to_string (kDescriptorSize) +
                                "-byte descriptors)");
  std::vector<ExtraDimension> dims;
  std::size_t at = rec.size;
  for (std::size_t k = 0; k < body.size () / kDescriptorSize; ++k) {
    const std::uint8_t* d = body.data () + k * kDescriptorSize;
    const int type = d[kDescType];
    const std::uint8_t options = d[kDescOptions];
    std::size_t size;
    if (type == 0)
      size = options; // undocumented bytes: options holds their number
    else if (type <= 10)
      size = kExtraTypeSize[type];
    else if (type <= 30)
      size = kExtraTypeSize[(type - 1) % 10 + 1] * (type <= 20 ? 2 : 3);
    else
      throw InputError (path, "corrupt Extra Bytes record (dimension " + std::to_string (k + 1) +
                                  " has the unknown data type " + std::to_string (type) + ")");
    if (type >= 1 && type <= 10) {
      ExtraDimension e;
      e.record_offset = at;
      e.type = type;
      e.scaled = (options & (kOptionScale | kOptionOffset)) != 0;
      e.scale = (options & kOptionScale) ? getF64 (d + kDescScale) : 1.0;
      e.offset = (options & kOptionOffset) ? getF64 (d + kDescOffset) : 0.0;
      const std::string name = extraFieldName (fixedString (d + kDescName, kDescNameSize), k, blob);
      if (!std::isfinite (e.scale) || e.scale == 0.0)
        throw InputError (path, "corrupt Extra Bytes record (dimension " + name + " has the scale " +
                                    fmtNumber (e.scale) + "; it must be finite and non-zero)");
      if (!std::isfinite (e.offset))
        throw InputError (path, "corrupt Extra Bytes record (dimension " + name + " has the offset " +
                                    fmtNumber (e.offset) + "; it must be finite)");
      pcl::PCLPointField f;
      f.name = name;
      f.offset = step;
      f.datatype = extraBlobType (type, e.scaled);
      f.count = 1;
      blob.fields.push_back (f);
      e.blob_offset = step;
      step += blobTypeSize (f.datatype);
      dims.push_back (e);
    }
    at += size;
  }
  if (at > record_length)
    throw InputError (path, "corrupt Extra Bytes record (dimensions need " + std::to_string (at - rec.size) +
                                " bytes, records have " + std::to_string (record_length - rec.size) + ")");
  return dims;
}
} // namespace

namespace detail
{
LasHeader
readLasHeader (std::ifstream& in, const std::string& path)
{
  if (detail::lowerExtension (path) == ".laz")
    throw InputError (path, kLazMessage);
  std::error_code ec;
  if (!fs::exists (path, ec))
    throw InputError (path, "no such file");
  if (fs::is_directory (path, ec))
    throw InputError (path, "is a directory, not a LAS file");
  in.open (path, std::ios::binary);
  if (!in)
    throw InputError (path, "cannot open the file for reading");
  in.seekg (0, std::ios::end);
  const std::streamoff end = in.tellg ();
  if (end < 0)
    throw InputError (path, "cannot read the file (its size is unknown)");
  const std::uint64_t file_size = static_cast<std::uint64_t> (end);
  in.seekg (0, std::ios::beg);

  // The largest header the reader looks into is 1.4's; read what the file has of it.
  std::array<std::uint8_t, 375> h{};
  const std::size_t head = static_cast<std::size_t> (std::min<std::uint64_t> (file_size, h.size ()));
  if (!in.read (reinterpret_cast<char*> (h.data ()), static_cast<std::streamsize> (head)))
    throw InputError (path, "cannot read the LAS header");

  if (head < 4 || std::memcmp (h.data (), "LASF", 4) != 0)
    throw InputError (path, "not a LAS file (no LASF signature)");
  if (head < kVersionMinor + 1)
    throw InputError (path, "truncated LAS header (the file has only " + std::to_string (file_size) + " bytes)");
  const int major = h[kVersionMajor], minor = h[kVersionMinor];
  if (major != 1 || minor > 4)
    throw InputError (path, "unsupported LAS version " + versionString (major, minor) +
                                " (versions 1.0 to 1.4 are accepted)");
  const std::size_t min_header = minimumHeaderSize (minor);
  const std::string version = "LAS " + versionString (major, minor);
  if (file_size < min_header)
    throw InputError (path, "truncated LAS header (the file has " + std::to_string (file_size) + " bytes, a " +
                                version + " header needs " + std::to_string (min_header) + ")");

  const std::uint16_t header_size = getU16 (&h[kHeaderSize]);
  if (header_size < min_header)
    throw InputError (path, "invalid LAS header size " + std::to_string (header_size) + " (a " + version +
                                " header has at least " + std::to_string (min_header) + " bytes)");
  const std::uint32_t offset_to_points = getU32 (&h[kOffsetToPoints]);
  if (offset_to_points < header_size)
    throw InputError (path, "invalid offset to point data " + std::to_string (offset_to_points) + " (inside the " +
                                std::to_string (header_size) + "-byte header)");
  if (offset_to_points > file_size)
    throw InputError (path, "invalid offset to point data " + std::to_string (offset_to_points) +
                                " (beyond the end of the " + std::to_string (file_size) + "-byte file)");

  const int format_byte = h[kFormatId];
  // LASzip marks compressed files by setting bit 7 (and bit 6 in some versions) of the id.
  if (format_byte & 0xc0)
    throw InputError (path, kLazMessage);
  const int format = format_byte & 0x3f;
  if (format > 10)
    throw InputError (path,
                      "unsupported point data format " + std::to_string (format) + " (formats 0 to 10 are supported)");
  const RecordLayout rec = recordLayout (format);
  const std::uint16_t record_length = getU16 (&h[kRecordLength]);
  if (record_length < rec.size)
    throw InputError (path, "point data record length " + std::to_string (record_length) + " is shorter than the " +
                                std::to_string (rec.size) + " bytes of point format " + std::to_string (format));

  double scale[3], offset[3];
  static const char axes[3] = {'x', 'y', 'z'};
  for (int a = 0; a < 3; ++a) {
    scale[a] = getF64 (&h[kScale + 8 * a]);
    offset[a] = getF64 (&h[kOffset + 8 * a]);
    if (!std::isfinite (scale[a]) || scale[a] == 0.0)
      throw InputError (path, std::string ("invalid ") + axes[a] + " scale factor " + fmtNumber (scale[a]) +
                                  " (it must be finite and non-zero)");
    if (!std::isfinite (offset[a]))
      throw InputError (path, std::string ("invalid ") + axes[a] + " offset " + fmtNumber (offset[a]) +
                                  " (it must be finite)");
  }

  std::uint64_t count = getU32 (&h[kLegacyCount]);
  if (minor == 4) {
    const std::uint64_t count64 = getU64 (&h[kCount64]);
    if (count64 != 0)
      count = count64;
  }
  // Division, not multiplication, so a hostile count cannot overflow; the points may be
  // followed by other data (extended variable length records), which is not an error.
  const std::uint64_t available = (file_size - offset_to_points) / record_length;
  if (count > available)
    throw InputError (path, "truncated LAS data (the header announces " + std::to_string (count) +
                                " points, the file holds " + std::to_string (available) + ")");

  LasHeader l;
  l.minor = minor;
  l.header_size = header_size;
  l.offset_to_points = offset_to_points;
  l.num_vlrs = getU32 (&h[kNumVlrs]);
  l.format = format;
  l.record_length = record_length;
  l.count = count;
  for (int a = 0; a < 3; ++a) {
    l.scale[a] = scale[a];
    l.offset[a] = offset[a];
  }
  l.file_size = file_size;
  return l;
}

} // namespace detail

using detail::LasHeader;
using detail::readLasHeader;

pcl::PCLPointCloud2
readLas (const std::string& path)
{
  std::ifstream in;
  const LasHeader lh = readLasHeader (in, path);
  const std::uint64_t count = lh.count;
  const std::uint32_t header_size = lh.header_size, offset_to_points = lh.offset_to_points;
  const std::uint16_t record_length = lh.record_length;
  const RecordLayout rec = recordLayout (lh.format);
  const double* scale = lh.scale;
  const double* offset = lh.offset;
  bool has_extra_bytes = false;
  const std::vector<std::uint8_t> extra_bytes =
      readExtraBytesRecord (in, path, header_size, offset_to_points, lh.num_vlrs, has_extra_bytes);

  pcl::PCLPointCloud2 blob;
  const BlobLayout l = makeBlobFields (rec, blob);
  std::uint32_t step = l.step;
  std::vector<ExtraDimension> extras;
  if (has_extra_bytes)
    extras = extraDimensions (path, extra_bytes, rec, record_length, blob, step);
  blob.height = 1;
  blob.is_dense = false;
  blob.point_step = step;
  const std::uint64_t max_index = std::numeric_limits<pcl::uindex_t>::max ();
  if (count > max_index / step)
    throw InputError (path, "too many points for one cloud (" + std::to_string (count) + " points of " +
                                std::to_string (step) + " bytes exceed the " + std::to_string (max_index) +
                                "-byte limit of a point cloud blob)");
  blob.width = static_cast<pcl::uindex_t> (count);
  blob.row_step = static_cast<pcl::uindex_t> (count * step);
  if (count == 0)
    return blob;
  blob.data.resize (static_cast<std::size_t> (count) * step);

  // Read the records in chunks so the raw bytes never need a second copy of the cloud.
  in.seekg (static_cast<std::streamoff> (offset_to_points), std::ios::beg);
  const std::size_t chunk_records = std::max<std::size_t> (1, (std::size_t (1) << 22) / record_length);
  std::vector<std::uint8_t> buffer;
  std::uint64_t done = 0;
  while (done < count) {
    const std::size_t n = static_cast<std::size_t> (std::min<std::uint64_t> (chunk_records, count - done));
    buffer.resize (n * record_length);
    if (!in.read (reinterpret_cast<char*> (buffer.data ()), static_cast<std::streamsize> (buffer.size ())))
      throw InputError (path, "truncated LAS data (the file ended after " +
                                  std::to_string (done + static_cast<std::uint64_t> (in.gcount ()) / record_length) +
                                  " of " + std::to_string (count) + " points)");
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint8_t* record = buffer.data () + i * record_length;
      std::uint8_t* row = blob.data.data () + static_cast<std::size_t> (done + i) * step;
      decodeRecord (record, rec, l, scale, offset, row);
      for (const ExtraDimension& e : extras)
        decodeExtra (record, e, row);
    }
    done += n;
  }
  return blob;
}

namespace
{
/** An optional numeric field of the blob being written: 0 when absent or non-finite. */
struct FieldReader
{
  const pcl::PCLPointCloud2& blob;
  const pcl::PCLPointField* field;
  double
  operator() (std::size_t i) const
  {
    if (!field)
      return 0.0;
    const double v = blobFieldValue (blob, *field, i);
    return std::isfinite (v) ? v : 0.0;
  }
};

/** The fields writeLas stores in the standard part of a record (when the format has
  * room for them); any other field can be an Extra Bytes dimension. */
bool
isStandardLasField (const std::string& name)
{
  static const char* const names[] = {"x",
                                      "y",
                                      "z",
                                      "intensity",
                                      "return_number",
                                      "number_of_returns",
                                      "classification",
                                      "scan_angle",
                                      "user_data",
                                      "point_source_id",
                                      "gps_time",
                                      "red",
                                      "green",
                                      "blue",
                                      "nir"};
  return std::any_of (std::begin (names), std::end (names), [&] (const char* n) { return name == n; });
}

/** One element of a blob field written as an Extra Bytes dimension. */
struct ExtraOut
{
  std::string name;
  std::uint32_t blob_offset; // of the element in a blob point
  std::uint8_t type;         // Extra Bytes data type
  std::size_t size;
};

/** The Extra Bytes data type of a PCL datatype, 0 for none. */
std::uint8_t
extraTypeOf (std::uint8_t datatype)
{
  using F = pcl::PCLPointField;
  switch (datatype) {
  case F::UINT8:
    return 1;
  case F::INT8:
    return 2;
  case F::UINT16:
    return 3;
  case F::INT16:
    return 4;
  case F::UINT32:
    return 5;
  case F::INT32:
    return 6;
  case F::FLOAT32:
    return 9;
  case F::FLOAT64:
    return 10;
  default:
    return 0;
  }
}

/** The dimensions writeLas adds for the chosen fields (null: every field that is not a
  * standard one, except PCL's padding fields "_"), one per element. */
std::vector<ExtraOut>
chooseExtras (const std::string& path, const pcl::PCLPointCloud2& blob, const std::vector<std::string>* chosen)
{
  std::vector<const pcl::PCLPointField*> fields;
  if (chosen) {
    for (const std::string& name : *chosen) {
      const pcl::PCLPointField* f = blobField (blob, name);
      if (!f)
        throw OutputError (path, "cannot write LAS: no field '" + name + "' for the extra bytes");
      if (isStandardLasField (name))
        throw OutputError (path, "cannot write LAS: '" + name + "' is a standard LAS field, not an extra bytes one");
      fields.push_back (f);
    }
  }
  else
    for (const pcl::PCLPointField& f : blob.fields)
      if (!isStandardLasField (f.name) && f.name != "_")
        fields.push_back (&f);

  std::vector<ExtraOut> out;
  for (const pcl::PCLPointField* f : fields) {
    const std::uint8_t type = extraTypeOf (f->datatype);
    if (type == 0)
      throw OutputError (path, "cannot write LAS: field '" + f->name + "' has the datatype " +
                                   std::to_string (f->datatype) + ", which has no extra bytes type");
    const std::size_t size = kExtraTypeSize[type];
    if (static_cast<std::uint64_t> (f->offset) + static_cast<std::uint64_t> (f->count) * size > blob.point_step)
      throw OutputError (path, "cannot write LAS: field '" + f->name + "' lies beyond the " +
                                   std::to_string (blob.point_step) + "-byte point");
    for (std::uint32_t k = 0; k < f->count; ++k) {
      ExtraOut e;
      e.name = f->count == 1 ? f->name : f->name + "_" + std::to_string (k);
      e.blob_offset = static_cast<std::uint32_t> (f->offset + k * size);
      e.type = type;
      e.size = size;
      if (e.name.size () >= kDescNameSize)
        throw OutputError (path, "cannot write LAS: the extra bytes name '" + e.name + "' is longer than " +
                                     std::to_string (kDescNameSize - 1) + " characters");
      for (const ExtraOut& o : out)
        if (o.name == e.name)
          throw OutputError (path, "cannot write LAS: two extra bytes dimensions are named '" + e.name + "'");
      out.push_back (e);
    }
  }
  return out;
}

/** Copy an extra bytes element from a blob point to a record, little-endian, bit for bit. */
void
encodeExtra (const std::uint8_t* point, const ExtraOut& e, std::uint8_t* p)
{
  const std::uint8_t* src = point + e.blob_offset;
  switch (e.size) {
  case 1:
    p[0] = src[0];
    break;
  case 2: {
    std::uint16_t v;
    std::memcpy (&v, src, 2);
    putU16 (p, v);
    break;
  }
  case 4: {
    std::uint32_t v;
    std::memcpy (&v, src, 4);
    putU32 (p, v);
    break;
  }
  default: {
    std::uint64_t v;
    std::memcpy (&v, src, 8);
    putU64 (p, v);
    break;
  }
  }
}

/** v rounded to the nearest integer and clamped to [lo, hi]. */
long long
roundClamp (double v, long long lo, long long hi)
{
  const double r = std::round (v);
  if (r <= static_cast<double> (lo))
    return lo;
  if (r >= static_cast<double> (hi))
    return hi;
  return static_cast<long long> (r);
}

/** Smallest power-of-ten scale, 0.0001 or coarser, at which the range from the offset
  * fits an int32 (with one unit to spare for rounding); 0 when none does. */
double
chooseScale (double range)
{
  const double limit = static_cast<double> (std::numeric_limits<std::int32_t>::max ()) - 1.0;
  for (int k = -4; k <= 300; ++k) {
    const double s = std::pow (10.0, k);
    if (range / s <= limit)
      return s;
  }
  return 0.0;
}
} // namespace

void
writeLas (const std::string& path, const pcl::PCLPointCloud2& blob, int point_format, int minor_version,
          const std::vector<std::string>* extra_fields)
{
  if (point_format < 0 || point_format > 10)
    throw OutputError (path,
                       "cannot write LAS point format " + std::to_string (point_format) + " (formats 0 to 10 exist)");
  if (minor_version < 0 || minor_version > 4)
    throw OutputError (path,
                       "cannot write LAS version 1." + std::to_string (minor_version) + " (versions 1.0 to 1.4 exist)");
  if (point_format > 5 && minor_version < 4)
    throw OutputError (path, "cannot write point format " + std::to_string (point_format) + " in LAS 1." +
                                 std::to_string (minor_version) + " (formats 6 to 10 need LAS 1.4)");
  const pcl::PCLPointField *fx = blobField (blob, "x"), *fy = blobField (blob, "y"), *fz = blobField (blob, "z");
  if (!fx || !fy || !fz)
    throw OutputError (path, "cannot write LAS: the cloud has no x, y, z fields");
  const std::size_t n = static_cast<std::size_t> (blob.width) * blob.height;
  const std::size_t row_step = blob.row_step ? blob.row_step : static_cast<std::size_t> (blob.width) * blob.point_step;
  if (n > 0 &&
      blob.data.size () < (blob.height - 1) * row_step + static_cast<std::size_t> (blob.width) * blob.point_step)
    throw OutputError (path, "cannot write LAS: the cloud's data is shorter than its points");
  if (minor_version < 4 && n > std::numeric_limits<std::uint32_t>::max ())
    throw OutputError (path, "cannot write " + std::to_string (n) + " points in LAS 1." +
                                 std::to_string (minor_version) + " (at most 2^32 - 1)");

  // Coordinates: offset = minimum rounded down, scale from the range (see the header).
  const pcl::PCLPointField* fxyz[3] = {fx, fy, fz};
  double lo[3], hi[3], scale[3], offset[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::numeric_limits<double>::infinity ();
    hi[a] = -lo[a];
    for (std::size_t i = 0; i < n; ++i) {
      const double v = blobFieldValue (blob, *fxyz[a], i);
      if (!std::isfinite (v))
        throw OutputError (path, "cannot write LAS: point " + std::to_string (i) + " has a non-finite coordinate");
      lo[a] = std::min (lo[a], v);
      hi[a] = std::max (hi[a], v);
    }
    if (n == 0)
      lo[a] = hi[a] = 0.0;
    offset[a] = std::floor (lo[a]);
    scale[a] = chooseScale (hi[a] - offset[a]);
    if (scale[a] == 0.0)
      throw OutputError (path, "cannot write LAS: the coordinate range is too wide for any scale");
  }

  const RecordLayout rec = recordLayout (point_format);
  const std::vector<ExtraOut> extras = chooseExtras (path, blob, extra_fields);
  std::size_t record_size = rec.size;
  for (const ExtraOut& e : extras)
    record_size += e.size;
  if (record_size > std::numeric_limits<std::uint16_t>::max ())
    throw OutputError (path, "cannot write LAS: the extra bytes make records of " + std::to_string (record_size) +
                                 " bytes (at most 65535)");
  const std::size_t vlr_body = extras.size () * kDescriptorSize;
  if (vlr_body > std::numeric_limits<std::uint16_t>::max ())
    throw OutputError (path, "cannot write LAS: " + std::to_string (extras.size ()) +
                                 " extra bytes dimensions do not fit one record (at most " +
                                 std::to_string (std::numeric_limits<std::uint16_t>::max () / kDescriptorSize) + ")");
  // The Extra Bytes record is standard from LAS 1.4 on; it is written into 1.0–1.3 files
  // too, where PDAL and LAStools read it (and other readers skip an unknown record and
  // the bytes beyond the standard record).
  std::vector<std::uint8_t> vlr;
  if (!extras.empty ()) {
    vlr.assign (kVlrHeaderSize + vlr_body, 0);
    std::memcpy (&vlr[kVlrUserId], kLasfSpec, sizeof (kLasfSpec) - 1);
    putU16 (&vlr[kVlrRecordId], kExtraBytesRecordId);
    putU16 (&vlr[kVlrLength], static_cast<std::uint16_t> (vlr_body));
    const char description[] = "Extra Bytes";
    std::memcpy (&vlr[kVlrDescription], description, sizeof (description) - 1);
    for (std::size_t k = 0; k < extras.size (); ++k) {
      std::uint8_t* d = &vlr[kVlrHeaderSize + k * kDescriptorSize];
      d[kDescType] = extras[k].type; // options 0: no no-data value, range, scale or offset
      std::memcpy (d + kDescName, extras[k].name.data (), extras[k].name.size ());
    }
  }

  const std::size_t header_size = minimumHeaderSize (minor_version);
  std::vector<std::uint8_t> h (header_size, 0);
  std::memcpy (&h[0], "LASF", 4);
  // Global encoding: formats 6–10 require the coordinate system flag to say WKT (bit 4).
  putU16 (&h[6], point_format >= 6 ? 0x10 : 0x00);
  h[kVersionMajor] = 1;
  h[kVersionMinor] = static_cast<std::uint8_t> (minor_version);
  const char system_id[] = "pcl_subsym", software[] = "pcl_subsym writeLas";
  std::memcpy (&h[kSystemId], system_id, sizeof (system_id) - 1);
  std::memcpy (&h[kSoftware], software, sizeof (software) - 1);
  putU16 (&h[kHeaderSize], static_cast<std::uint16_t> (header_size));
  putU32 (&h[kOffsetToPoints], static_cast<std::uint32_t> (header_size + vlr.size ()));
  putU32 (&h[kNumVlrs], vlr.empty () ? 0 : 1);
  h[kFormatId] = static_cast<std::uint8_t> (point_format);
  putU16 (&h[kRecordLength], static_cast<std::uint16_t> (record_size));
  for (int a = 0; a < 3; ++a) {
    putF64 (&h[kScale + 8 * a], scale[a]);
    putF64 (&h[kOffset + 8 * a], offset[a]);
  }

  FieldReader intensity{blob, blobField (blob, "intensity")}, return_number{blob, blobField (blob, "return_number")},
      number_of_returns{blob, blobField (blob, "number_of_returns")},
      classification{blob, blobField (blob, "classification")}, scan_angle{blob, blobField (blob, "scan_angle")},
      user_data{blob, blobField (blob, "user_data")}, point_source_id{blob, blobField (blob, "point_source_id")},
      gps_time{blob, blobField (blob, "gps_time")}, red{blob, blobField (blob, "red")},
      green{blob, blobField (blob, "green")}, blue{blob, blobField (blob, "blue")}, nir{blob, blobField (blob, "nir")};

  std::ofstream out (path, std::ios::binary | std::ios::trunc);
  if (!out)
    throw OutputError (path, "cannot write the LAS file (cannot open it for writing)");
  out.write (reinterpret_cast<const char*> (h.data ()), static_cast<std::streamsize> (h.size ()));
  out.write (reinterpret_cast<const char*> (vlr.data ()), static_cast<std::streamsize> (vlr.size ()));

  std::int32_t qlo[3], qhi[3];
  std::fill (qlo, qlo + 3, std::numeric_limits<std::int32_t>::max ());
  std::fill (qhi, qhi + 3, std::numeric_limits<std::int32_t>::min ());
  std::uint64_t by_return[15] = {};
  const std::size_t chunk = 65536;
  std::vector<std::uint8_t> buffer;
  for (std::size_t start = 0; start < n && out; start += chunk) {
    const std::size_t m = std::min (chunk, n - start);
    buffer.assign (m * record_size, 0);
    for (std::size_t j = 0; j < m; ++j) {
      const std::size_t i = start + j;
      std::uint8_t* p = buffer.data () + j * record_size;
      for (int a = 0; a < 3; ++a) {
        const double v = blobFieldValue (blob, *fxyz[a], i);
        const auto q = static_cast<std::int32_t> (std::llround ((v - offset[a]) / scale[a]));
        putI32 (p + 4 * a, q);
        qlo[a] = std::min (qlo[a], q);
        qhi[a] = std::max (qhi[a], q);
      }
      putU16 (p + 12, static_cast<std::uint16_t> (roundClamp (intensity (i), 0, 65535)));
      const long long ret_max = rec.legacy ? 7 : 15;
      const long long ret = roundClamp (return_number (i), 0, ret_max);
      const long long num = roundClamp (number_of_returns (i), 0, ret_max);
      if (ret >= 1 && ret <= 15)
        ++by_return[ret - 1];
      if (rec.legacy) {
        p[14] = static_cast<std::uint8_t> (ret | (num << 3));
        p[15] = static_cast<std::uint8_t> (roundClamp (classification (i), 0, 31));
        p[16] = static_cast<std::uint8_t> (static_cast<std::int8_t> (roundClamp (scan_angle (i), -128, 127)));
        p[17] = static_cast<std::uint8_t> (roundClamp (user_data (i), 0, 255));
        putU16 (p + 18, static_cast<std::uint16_t> (roundClamp (point_source_id (i), 0, 65535)));
      }
      else {
        p[14] = static_cast<std::uint8_t> (ret | (num << 4));
        p[16] = static_cast<std::uint8_t> (roundClamp (classification (i), 0, 255));
        p[17] = static_cast<std::uint8_t> (roundClamp (user_data (i), 0, 255));
        putI16 (p + 18, static_cast<std::int16_t> (roundClamp (scan_angle (i) / 0.006, -32768, 32767)));
        putU16 (p + 20, static_cast<std::uint16_t> (roundClamp (point_source_id (i), 0, 65535)));
      }
      if (rec.gps_time >= 0)
        putF64 (p + rec.gps_time, gps_time (i));
      if (rec.rgb >= 0) {
        putU16 (p + rec.rgb, static_cast<std::uint16_t> (roundClamp (red (i), 0, 65535)));
        putU16 (p + rec.rgb + 2, static_cast<std::uint16_t> (roundClamp (green (i), 0, 65535)));
        putU16 (p + rec.rgb + 4, static_cast<std::uint16_t> (roundClamp (blue (i), 0, 65535)));
      }
      if (rec.nir >= 0)
        putU16 (p + rec.nir, static_cast<std::uint16_t> (roundClamp (nir (i), 0, 65535)));
      // Wave packet descriptors (formats 4, 5, 9, 10) stay zero: no waveform data.
      if (!extras.empty ()) {
        const std::uint8_t* point =
            blob.data.data () + (i / blob.width) * row_step + (i % blob.width) * blob.point_step;
        std::uint8_t* q = p + rec.size;
        for (const ExtraOut& e : extras) {
          encodeExtra (point, e, q);
          q += e.size;
        }
      }
    }
    out.write (reinterpret_cast<const char*> (buffer.data ()), static_cast<std::streamsize> (buffer.size ()));
  }

  // Bounds of the stored (quantised) coordinates, and the point counts, now known.
  for (int a = 0; a < 3; ++a) {
    const double qmax = n ? qhi[a] * scale[a] + offset[a] : 0.0, qmin = n ? qlo[a] * scale[a] + offset[a] : 0.0;
    putF64 (&h[kBounds + 16 * a], qmax);
    putF64 (&h[kBounds + 16 * a + 8], qmin);
  }
  // The legacy counts stay 0 where LAS 1.4 forbids them (formats 6–10, or too many points).
  const bool legacy_counts =
      minor_version < 4 || (point_format <= 5 && n <= std::numeric_limits<std::uint32_t>::max ());
  if (legacy_counts) {
    putU32 (&h[kLegacyCount], static_cast<std::uint32_t> (n));
    for (int r = 0; r < 5; ++r)
      putU32 (&h[kLegacyByReturn + 4 * r], static_cast<std::uint32_t> (by_return[r]));
  }
  if (minor_version >= 3)
    putU64 (&h[kWaveformStart], 0);
  if (minor_version == 4) {
    putU64 (&h[kEvlrStart], 0);
    putU32 (&h[kNumEvlrs], 0);
    putU64 (&h[kCount64], n);
    for (int r = 0; r < 15; ++r)
      putU64 (&h[kByReturn64 + 8 * r], by_return[r]);
  }
  out.seekp (0, std::ios::beg);
  out.write (reinterpret_cast<const char*> (h.data ()), static_cast<std::streamsize> (h.size ()));
  out.close ();
  if (!out)
    throw OutputError (path, "cannot write the LAS file (write error)");
}

} // namespace pcl_subsym
