/*
 * LAS reader and writer: hand-made files laid out byte by byte after the LAS tables,
 * round trips through writeLas, and malformed or hostile files.
 */
#include <gtest/gtest.h>

#include "tool_runner.h"

#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/io/las_io.h>

#include <pcl/common/io.h>
#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

using namespace pcl_subsym;
using pcl_subsym::test::ScratchDir;

namespace
{
/** Little-endian bytes, written at explicit offsets (grows as needed). */
struct Bytes
{
  std::vector<std::uint8_t> b;

  void
  put (std::size_t off, std::uint64_t v, int n)
  {
    if (b.size () < off + n)
      b.resize (off + n, 0);
    for (int k = 0; k < n; ++k)
      b[off + k] = static_cast<std::uint8_t> (v >> (8 * k));
  }
  void
  u8 (std::size_t off, std::uint8_t v)
  {
    put (off, v, 1);
  }
  void
  u16 (std::size_t off, std::uint16_t v)
  {
    put (off, v, 2);
  }
  void
  u32 (std::size_t off, std::uint32_t v)
  {
    put (off, v, 4);
  }
  void
  u64 (std::size_t off, std::uint64_t v)
  {
    put (off, v, 8);
  }
  void
  i16 (std::size_t off, std::int16_t v)
  {
    put (off, static_cast<std::uint16_t> (v), 2);
  }
  void
  i32 (std::size_t off, std::int32_t v)
  {
    put (off, static_cast<std::uint32_t> (v), 4);
  }
  void
  f64 (std::size_t off, double v)
  {
    std::uint64_t u;
    std::memcpy (&u, &v, 8);
    put (off, u, 8);
  }
  void
  append (const Bytes& o)
  {
    b.insert (b.end (), o.b.begin (), o.b.end ());
  }
  void
  append (std::size_t n, std::uint8_t fill)
  {
    b.insert (b.end (), n, fill);
  }
  void
  text (std::size_t off, const std::string& s)
  {
    if (b.size () < off + s.size ())
      b.resize (off + s.size (), 0);
    std::memcpy (b.data () + off, s.data (), s.size ());
  }
  static Bytes
  filled (std::size_t n, std::uint8_t fill)
  {
    Bytes f;
    f.b.assign (n, fill);
    return f;
  }
};

/** A variable length record after the LAS table "Variable Length Record Header": a
  * 54-byte header, then the body. */
Bytes
vlr (const std::string& user_id, std::uint16_t record_id, const Bytes& body)
{
  Bytes v;
  v.b.assign (54, 0);
  v.text (2, user_id);
  v.u16 (18, record_id);
  v.u16 (20, static_cast<std::uint16_t> (body.b.size ()));
  v.text (22, "pcl_subsym test record");
  v.append (body);
  return v;
}

/** One 192-byte Extra Bytes descriptor (type, options, name; a scale and an offset for
  * the first element). */
Bytes
descriptor (int type, int options, const std::string& name, double scale = 0.0, double offset = 0.0)
{
  Bytes d;
  d.b.assign (192, 0);
  d.u8 (2, static_cast<std::uint8_t> (type));
  d.u8 (3, static_cast<std::uint8_t> (options));
  d.text (4, name);
  d.f64 (112, scale);
  d.f64 (136, offset);
  d.text (160, "described by the test");
  return d;
}

/** A public header block after the LAS table "Public Header Block" (1.0–1.4), points
  * right after it. */
Bytes
lasHeader (int minor, int format, int record_length, std::uint32_t legacy_count, std::uint64_t count64,
           std::array<double, 3> scale, std::array<double, 3> offset)
{
  const std::size_t size = minor <= 2 ? 227 : minor == 3 ? 235 : 375;
  Bytes h;
  h.b.assign (size, 0);
  std::memcpy (h.b.data (), "LASF", 4);
  h.u8 (24, 1);                                  // version major
  h.u8 (25, static_cast<std::uint8_t> (minor));  // version minor
  h.u16 (94, static_cast<std::uint16_t> (size)); // header size
  h.u32 (96, static_cast<std::uint32_t> (size)); // offset to point data
  h.u32 (100, 0);                                // number of VLRs
  h.u8 (104, static_cast<std::uint8_t> (format));
  h.u16 (105, static_cast<std::uint16_t> (record_length));
  h.u32 (107, legacy_count);
  for (int a = 0; a < 3; ++a) {
    h.f64 (131 + 8 * a, scale[a]);
    h.f64 (155 + 8 * a, offset[a]);
  }
  if (minor == 4)
    h.u64 (247, count64);
  return h;
}

void
writeFile (const std::string& path, const Bytes& bytes)
{
  std::ofstream out (path, std::ios::binary);
  out.write (reinterpret_cast<const char*> (bytes.b.data ()), static_cast<std::streamsize> (bytes.b.size ()));
  ASSERT_TRUE (out.good ()) << path;
}

Bytes
readFile (const std::string& path)
{
  Bytes b;
  const std::string s = pcl_subsym::test::readAll (path);
  b.b.assign (s.begin (), s.end ());
  return b;
}

std::uint32_t
u32At (const Bytes& raw, std::size_t off)
{
  return std::uint32_t (raw.b[off]) | (std::uint32_t (raw.b[off + 1]) << 8) | (std::uint32_t (raw.b[off + 2]) << 16) |
         (std::uint32_t (raw.b[off + 3]) << 24);
}

std::uint16_t
u16At (const Bytes& raw, std::size_t off)
{
  return static_cast<std::uint16_t> (raw.b[off] | (raw.b[off + 1] << 8));
}

double
value (const pcl::PCLPointCloud2& blob, const std::string& name, std::size_t i)
{
  const pcl::PCLPointField* f = blobField (blob, name);
  if (!f) {
    ADD_FAILURE () << "no field " << name;
    return std::numeric_limits<double>::quiet_NaN ();
  }
  return blobFieldValue (blob, *f, i);
}

std::vector<std::string>
fieldNames (const pcl::PCLPointCloud2& blob)
{
  std::vector<std::string> names;
  for (const auto& f : blob.fields)
    names.push_back (f.name);
  return names;
}

bool
hasGps (int format)
{
  return format != 0 && format != 2;
}
bool
hasRgb (int format)
{
  return format == 2 || format == 3 || format == 5 || format == 7 || format == 8 || format == 10;
}
std::vector<std::string>
expectedNames (int format)
{
  std::vector<std::string> n = {"x",
                                "y",
                                "z",
                                "intensity",
                                "return_number",
                                "number_of_returns",
                                "classification",
                                "scan_angle",
                                "user_data",
                                "point_source_id"};
  if (hasGps (format))
    n.push_back ("gps_time");
  if (hasRgb (format)) {
    n.push_back ("red");
    n.push_back ("green");
    n.push_back ("blue");
  }
  if (format == 8 || format == 10)
    n.push_back ("nir");
  return n;
}

/** The call must throw E (InputError from the reader, OutputError from the writer) whose
  * problem contains needle. */
template <typename E, typename Call>
void
expectFileError (Call call, const std::string& needle, const char* kind)
{
  try {
    call ();
    ADD_FAILURE () << "no " << kind << "; expected one saying '" << needle << "'";
  }
  catch (const E& e) {
    EXPECT_NE (e.problem ().find (needle), std::string::npos)
        << "message '" << e.what () << "' does not contain '" << needle << "'";
    EXPECT_FALSE (e.problem ().empty ());
    EXPECT_TRUE (std::islower (static_cast<unsigned char> (e.problem ()[0])) || e.problem ().rfind ("LAZ", 0) == 0)
        << e.what ();
    EXPECT_NE (e.problem ().back (), '.') << e.what ();
  }
  catch (const std::exception& e) {
    ADD_FAILURE () << "expected " << kind << ", got: " << e.what ();
  }
}

template <typename Call>
void
expectInputError (Call call, const std::string& needle)
{
  expectFileError<InputError> (call, needle, "InputError");
}

template <typename Call>
void
expectOutputError (Call call, const std::string& needle)
{
  expectFileError<OutputError> (call, needle, "OutputError");
}

#define EXPECT_LAS_ERROR(path, needle)                                                                                 \
  do {                                                                                                                 \
    SCOPED_TRACE (needle);                                                                                             \
    expectInputError ([&] { readLas (path); }, needle);                                                                \
  } while (false)

/** A valid file to corrupt: LAS 1.2 format 1, scale 0.01, two points. */
Bytes
validFormat1 ()
{
  Bytes f = lasHeader (2, 1, 28, 2, 0, {0.01, 0.01, 0.01}, {1000, 2000, 0});
  for (int i = 0; i < 2; ++i) {
    Bytes r;
    r.i32 (0, 12345 + i);
    r.i32 (4, -500);
    r.i32 (8, 77);
    r.u16 (12, 300);
    r.u8 (14, 0x09); // return 1 of 1
    r.u8 (15, 2);
    r.f64 (20, 1.5);
    f.append (r);
  }
  return f;
}
} // namespace

// ---------------------------------------------------------------- hand-made files

TEST (LasRead, Format0HandMadeVersion12)
{
  ScratchDir dir ("las");
  Bytes f = lasHeader (2, 0, 20, 2, 0, {0.01, 0.01, 0.001}, {1000, 2000, -5});
  Bytes r;
  r.i32 (0, 12345);
  r.i32 (4, -500);
  r.i32 (8, 77);
  r.u16 (12, 300);
  r.u8 (14, 2 | (3 << 3) | 0xc0); // return 2 of 3, scan direction and edge of flight line set
  r.u8 (15, 6 | 0xe0);            // class 6 with the synthetic, key-point and withheld flags
  r.u8 (16, static_cast<std::uint8_t> (-12));
  r.u8 (17, 9);
  r.u16 (18, 4321);
  f.append (r);
  Bytes r2;
  r2.i32 (0, -1);
  r2.i32 (4, 0);
  r2.i32 (8, 2147483647);
  r2.u16 (12, 65535);
  r2.u8 (14, 7 | (7 << 3));
  r2.u8 (15, 31);
  r2.u8 (16, 90);
  r2.u8 (17, 255);
  r2.u16 (18, 65535);
  f.append (r2);
  writeFile (dir.file ("a.las"), f);

  const pcl::PCLPointCloud2 blob = readLas (dir.file ("a.las"));
  EXPECT_EQ (blob.width, 2u);
  EXPECT_EQ (blob.height, 1u);
  EXPECT_FALSE (blob.is_dense);
  EXPECT_EQ (fieldNames (blob), expectedNames (0));
  // Packed in order: 3 doubles, u16, 3 u8, float, u8, u16.
  const std::uint32_t offsets[] = {0, 8, 16, 24, 26, 27, 28, 29, 33, 34};
  const std::uint8_t types[] = {8, 8, 8, 4, 2, 2, 2, 7, 2, 4};
  for (std::size_t k = 0; k < blob.fields.size (); ++k) {
    EXPECT_EQ (blob.fields[k].offset, offsets[k]) << blob.fields[k].name;
    EXPECT_EQ (blob.fields[k].datatype, types[k]) << blob.fields[k].name;
    EXPECT_EQ (blob.fields[k].count, 1u);
  }
  EXPECT_EQ (blob.point_step, 36u);
  EXPECT_EQ (blob.row_step, 72u);
  EXPECT_EQ (blob.data.size (), 72u);

  EXPECT_DOUBLE_EQ (value (blob, "x", 0), 1123.45);
  EXPECT_DOUBLE_EQ (value (blob, "y", 0), 1995.0);
  EXPECT_DOUBLE_EQ (value (blob, "z", 0), -4.923);
  EXPECT_EQ (value (blob, "intensity", 0), 300);
  EXPECT_EQ (value (blob, "return_number", 0), 2);
  EXPECT_EQ (value (blob, "number_of_returns", 0), 3);
  EXPECT_EQ (value (blob, "classification", 0), 6);
  EXPECT_EQ (value (blob, "scan_angle", 0), -12);
  EXPECT_EQ (value (blob, "user_data", 0), 9);
  EXPECT_EQ (value (blob, "point_source_id", 0), 4321);

  EXPECT_DOUBLE_EQ (value (blob, "x", 1), 999.99);
  EXPECT_DOUBLE_EQ (value (blob, "z", 1), 2147483.647 - 5);
  EXPECT_EQ (value (blob, "intensity", 1), 65535);
  EXPECT_EQ (value (blob, "return_number", 1), 7);
  EXPECT_EQ (value (blob, "number_of_returns", 1), 7);
  EXPECT_EQ (value (blob, "classification", 1), 31);
  EXPECT_EQ (value (blob, "scan_angle", 1), 90);
  EXPECT_EQ (value (blob, "user_data", 1), 255);
  EXPECT_EQ (value (blob, "point_source_id", 1), 65535);
}

TEST (LasRead, Format1HandMadeVersion12)
{
  ScratchDir dir ("las");
  const Bytes f = validFormat1 ();
  writeFile (dir.file ("a.las"), f);
  const pcl::PCLPointCloud2 blob = readLas (dir.file ("a.las"));
  ASSERT_EQ (blob.width, 2u);
  EXPECT_EQ (fieldNames (blob), expectedNames (1));
  EXPECT_EQ (blobField (blob, "gps_time")->offset, 36u);
  EXPECT_EQ (blob.point_step, 44u);
  EXPECT_DOUBLE_EQ (value (blob, "x", 0), 1123.45);
  EXPECT_DOUBLE_EQ (value (blob, "x", 1), 1123.46);
  EXPECT_DOUBLE_EQ (value (blob, "y", 0), 1995.0);
  EXPECT_DOUBLE_EQ (value (blob, "z", 0), 0.77);
  EXPECT_EQ (value (blob, "return_number", 0), 1);
  EXPECT_EQ (value (blob, "number_of_returns", 0), 1);
  EXPECT_EQ (value (blob, "classification", 0), 2);
  EXPECT_EQ (value (blob, "gps_time", 1), 1.5);
}

TEST (LasRead, Format3HandMadeVersion12)
{
  ScratchDir dir ("las");
  Bytes f = lasHeader (2, 3, 34, 1, 0, {0.5, 0.25, 0.125}, {0, 0, 0});
  Bytes r;
  r.i32 (0, 3);
  r.i32 (4, -3);
  r.i32 (8, 8);
  r.u16 (12, 1);
  r.u8 (14, 1 | (2 << 3));
  r.u8 (15, 5);
  r.u8 (16, 30);
  r.u8 (17, 1);
  r.u16 (18, 2);
  r.f64 (20, 987654.25);
  r.u16 (28, 65535);
  r.u16 (30, 1234);
  r.u16 (32, 0);
  f.append (r);
  writeFile (dir.file ("a.las"), f);
  const pcl::PCLPointCloud2 blob = readLas (dir.file ("a.las"));
  ASSERT_EQ (blob.width, 1u);
  EXPECT_EQ (fieldNames (blob), expectedNames (3));
  EXPECT_EQ (blob.point_step, 50u);
  EXPECT_EQ (value (blob, "x", 0), 1.5);
  EXPECT_EQ (value (blob, "y", 0), -0.75);
  EXPECT_EQ (value (blob, "z", 0), 1.0);
  EXPECT_EQ (value (blob, "gps_time", 0), 987654.25);
  EXPECT_EQ (value (blob, "red", 0), 65535);
  EXPECT_EQ (value (blob, "green", 0), 1234);
  EXPECT_EQ (value (blob, "blue", 0), 0);
  EXPECT_EQ (value (blob, "scan_angle", 0), 30);
}

TEST (LasRead, Format5HandMadeSkipsWavePacket)
{
  ScratchDir dir ("las");
  Bytes f = lasHeader (3, 5, 63, 2, 0, {1, 1, 1}, {0, 0, 0});
  for (int i = 0; i < 2; ++i) {
    Bytes r;
    r.i32 (0, 10 + i);
    r.u16 (12, static_cast<std::uint16_t> (40 + i));
    r.f64 (20, 2.0 + i);
    r.u16 (28, static_cast<std::uint16_t> (100 + i));
    r.u16 (30, 200);
    r.u16 (32, 300);
    for (int k = 34; k < 63; ++k)
      r.u8 (k, 0xee); // wave packet descriptor
    f.append (r);
  }
  writeFile (dir.file ("a.las"), f);
  const pcl::PCLPointCloud2 blob = readLas (dir.file ("a.las"));
  ASSERT_EQ (blob.width, 2u);
  EXPECT_EQ (fieldNames (blob), expectedNames (5));
  EXPECT_EQ (value (blob, "x", 1), 11);
  EXPECT_EQ (value (blob, "intensity", 1), 41);
  EXPECT_EQ (value (blob, "gps_time", 1), 3.0);
  EXPECT_EQ (value (blob, "red", 1), 101);
  EXPECT_EQ (value (blob, "blue", 1), 300);
}

TEST (LasRead, Format6HandMadeVersion14)
{
  ScratchDir dir ("las");
  // Formats 6–10 leave the legacy count 0; the 64-bit count holds it.
  Bytes f = lasHeader (4, 6, 30, 0, 2, {0.001, 0.001, 0.001}, {500000, 4500000, 0});
  for (int i = 0; i < 2; ++i) {
    Bytes r;
    r.i32 (0, 123 + i);
    r.i32 (4, -456);
    r.i32 (8, 789);
    r.u16 (12, 4000);
    r.u8 (14, 9 | (12 << 4)); // return 9 of 12
    r.u8 (15, 0xff);          // classification flags, scanner channel, direction, edge
    r.u8 (16, 200);           // a class above 31: the whole byte
    r.u8 (17, 5);
    r.i16 (18, -2500); // -15 degrees
    r.u16 (20, 7);
    r.f64 (22, 3.0e8 + 0.125);
    f.append (r);
  }
  writeFile (dir.file ("a.las"), f);
  const pcl::PCLPointCloud2 blob = readLas (dir.file ("a.las"));
  ASSERT_EQ (blob.width, 2u);
  EXPECT_EQ (fieldNames (blob), expectedNames (6));
  EXPECT_DOUBLE_EQ (value (blob, "x", 0), 500000.123);
  EXPECT_DOUBLE_EQ (value (blob, "x", 1), 500000.124);
  EXPECT_DOUBLE_EQ (value (blob, "y", 0), 4499999.544);
  EXPECT_DOUBLE_EQ (value (blob, "z", 0), 0.789);
  EXPECT_EQ (value (blob, "intensity", 0), 4000);
  EXPECT_EQ (value (blob, "return_number", 0), 9);
  EXPECT_EQ (value (blob, "number_of_returns", 0), 12);
  EXPECT_EQ (value (blob, "classification", 0), 200);
  EXPECT_EQ (value (blob, "user_data", 0), 5);
  EXPECT_FLOAT_EQ (static_cast<float> (value (blob, "scan_angle", 0)), -15.0f);
  EXPECT_EQ (value (blob, "point_source_id", 0), 7);
  EXPECT_EQ (value (blob, "gps_time", 1), 3.0e8 + 0.125);
}

TEST (LasRead, Format10HandMadeVersion14)
{
  ScratchDir dir ("las");
  Bytes f = lasHeader (4, 10, 67, 0, 1, {0.01, 0.01, 0.01}, {0, 0, 0});
  Bytes r;
  r.i32 (0, 100);
  r.i32 (4, 200);
  r.i32 (8, 300);
  r.u8 (14, 1 | (1 << 4));
  r.u8 (16, 2);
  r.i16 (18, 1000); // 6 degrees
  r.f64 (22, 42.0);
  r.u16 (30, 11);
  r.u16 (32, 22);
  r.u16 (34, 33);
  r.u16 (36, 44); // near infrared
  for (int k = 38; k < 67; ++k)
    r.u8 (k, 0xee);
  f.append (r);
  writeFile (dir.file ("a.las"), f);
  const pcl::PCLPointCloud2 blob = readLas (dir.file ("a.las"));
  ASSERT_EQ (blob.width, 1u);
  EXPECT_EQ (fieldNames (blob), expectedNames (10));
  EXPECT_EQ (blob.point_step, 52u);
  EXPECT_DOUBLE_EQ (value (blob, "x", 0), 1.0);
  EXPECT_DOUBLE_EQ (value (blob, "z", 0), 3.0);
  EXPECT_FLOAT_EQ (static_cast<float> (value (blob, "scan_angle", 0)), 6.0f);
  EXPECT_EQ (value (blob, "gps_time", 0), 42.0);
  EXPECT_EQ (value (blob, "red", 0), 11);
  EXPECT_EQ (value (blob, "green", 0), 22);
  EXPECT_EQ (value (blob, "blue", 0), 33);
  EXPECT_EQ (value (blob, "nir", 0), 44);
}

TEST (LasRead, Version14CountChoice)
{
  ScratchDir dir ("las");
  const auto build = [] (std::uint32_t legacy, std::uint64_t count64) {
    Bytes f = lasHeader (4, 1, 28, legacy, count64, {1, 1, 1}, {0, 0, 0});
    for (int i = 0; i < 3; ++i) {
      Bytes r;
      r.i32 (0, i);
      f.append (r);
      f.b.resize (f.b.size () + 28 - r.b.size (), 0);
    }
    return f;
  };
  writeFile (dir.file ("legacy.las"), build (3, 0)); // 64-bit count 0: the legacy one
  EXPECT_EQ (readLas (dir.file ("legacy.las")).width, 3u);
  writeFile (dir.file ("both.las"), build (1, 2)); // the 64-bit one wins
  EXPECT_EQ (readLas (dir.file ("both.las")).width, 2u);
  // In LAS 1.2 the bytes at 247 are not a count.
  Bytes old = lasHeader (2, 1, 28, 3, 0, {1, 1, 1}, {0, 0, 0});
  old.append (3 * 28, 0);
  old.u64 (247, 1);
  writeFile (dir.file ("old.las"), old);
  EXPECT_EQ (readLas (dir.file ("old.las")).width, 3u);
}

TEST (LasRead, ExtraBytesPerRecord)
{
  ScratchDir dir ("las");
  // Format 1 with 7 extra bytes and format 6 with 3: the extras are skipped.
  Bytes f = lasHeader (2, 1, 35, 3, 0, {0.01, 0.01, 0.01}, {1000, 0, 0});
  for (int i = 0; i < 3; ++i) {
    Bytes r;
    r.i32 (0, 12345 + 100 * i);
    r.i32 (4, i);
    r.u16 (12, static_cast<std::uint16_t> (10 + i));
    r.u8 (15, static_cast<std::uint8_t> (i + 1));
    r.f64 (20, 0.5 * i);
    for (int k = 28; k < 35; ++k)
      r.u8 (k, 0xab);
    f.append (r);
  }
  writeFile (dir.file ("a.las"), f);
  const pcl::PCLPointCloud2 blob = readLas (dir.file ("a.las"));
  ASSERT_EQ (blob.width, 3u);
  EXPECT_EQ (blob.point_step, 44u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_DOUBLE_EQ (value (blob, "x", i), 1123.45 + i);
    EXPECT_DOUBLE_EQ (value (blob, "y", i), 0.01 * i);
    EXPECT_EQ (value (blob, "intensity", i), 10 + i);
    EXPECT_EQ (value (blob, "classification", i), i + 1);
    EXPECT_EQ (value (blob, "gps_time", i), 0.5 * i);
  }

  Bytes g = lasHeader (4, 6, 33, 0, 2, {1, 1, 1}, {0, 0, 0});
  for (int i = 0; i < 2; ++i) {
    Bytes r;
    r.i32 (8, 5 * i);
    r.u8 (16, static_cast<std::uint8_t> (40 + i));
    r.f64 (22, 7.0 * i);
    for (int k = 30; k < 33; ++k)
      r.u8 (k, 0xcd);
    g.append (r);
  }
  writeFile (dir.file ("b.las"), g);
  const pcl::PCLPointCloud2 b = readLas (dir.file ("b.las"));
  ASSERT_EQ (b.width, 2u);
  EXPECT_EQ (value (b, "z", 1), 5);
  EXPECT_EQ (value (b, "classification", 1), 41);
  EXPECT_EQ (value (b, "gps_time", 1), 7.0);
}

TEST (LasRead, VariableLengthRecordsAndTrailingDataAreSkipped)
{
  ScratchDir dir ("las");
  Bytes f = lasHeader (4, 0, 20, 1, 1, {1, 1, 1}, {0, 0, 0});
  // Two variable length records (60 and 54 bytes) and 2 spare bytes before the points.
  f.u32 (96, 375 + 60 + 54 + 2);
  f.u32 (100, 2);
  f.append (vlr ("LASF_Projection", 2112, Bytes::filled (6, 0x5a)));
  f.append (vlr ("pcl_subsym_test", 1, Bytes ()));
  f.append (2, 0xcc);
  Bytes r;
  r.i32 (0, 17);
  r.u16 (18, 0);
  f.append (r);
  f.append (100, 0x77); // an extended variable length record after the points
  writeFile (dir.file ("a.las"), f);
  const pcl::PCLPointCloud2 blob = readLas (dir.file ("a.las"));
  ASSERT_EQ (blob.width, 1u);
  EXPECT_EQ (value (blob, "x", 0), 17);
}

TEST (LasRead, ZeroPointsGiveAnEmptyBlobWithTheFields)
{
  ScratchDir dir ("las");
  writeFile (dir.file ("a.las"), lasHeader (4, 8, 38, 0, 0, {1, 1, 1}, {0, 0, 0}));
  const pcl::PCLPointCloud2 blob = readLas (dir.file ("a.las"));
  EXPECT_EQ (blob.width, 0u);
  EXPECT_EQ (blob.height, 1u);
  EXPECT_TRUE (blob.data.empty ());
  EXPECT_EQ (blob.point_step, 52u);
  EXPECT_EQ (fieldNames (blob), expectedNames (8));
}

// ---------------------------------------------------------------- round trips

namespace
{
const double kX0 = 500000.1234, kY0 = 4500000.5678, kZ0 = 12.3456;

/** Five points with every field readLas knows, as doubles. */
pcl::PCLPointCloud2
richCloud ()
{
  const std::vector<std::string> names = expectedNames (10);
  pcl::PCLPointCloud2 blob;
  for (std::size_t k = 0; k < names.size (); ++k) {
    pcl::PCLPointField f;
    f.name = names[k];
    f.offset = static_cast<std::uint32_t> (8 * k);
    f.datatype = pcl::PCLPointField::FLOAT64;
    f.count = 1;
    blob.fields.push_back (f);
  }
  blob.width = 5;
  blob.height = 1;
  blob.point_step = static_cast<std::uint32_t> (8 * names.size ());
  blob.row_step = blob.point_step * blob.width;
  blob.data.resize (blob.row_step);
  for (std::size_t i = 0; i < 5; ++i) {
    const double v[] = {
        kX0 + 1.5 * i, kY0 - 2.25 * i, kZ0 + 0.1 * i, 100.0 * i + 7, (i % 3) + 1.0,        3,
        2.0 + i,       -10.0 + 5 * i,  1.0 * i,       1000.0 + i,    1.0e5 + 0.123456 * i, 256.0 * i + 1,
        65535.0 - i,   3.0 * i,        60000.0 - i};
    std::memcpy (blob.data.data () + i * blob.point_step, v, sizeof (v));
  }
  return blob;
}

} // namespace

TEST (LasWrite, RoundTripEveryFormatAndVersion)
{
  ScratchDir dir ("las");
  const pcl::PCLPointCloud2 in = richCloud ();
  const std::size_t standard[] = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};
  for (int format = 0; format <= 10; ++format)
    for (int minor = 2; minor <= 4; ++minor) {
      if (format > 5 && minor < 4)
        continue;
      SCOPED_TRACE ("format " + std::to_string (format) + ", LAS 1." + std::to_string (minor));
      const std::string path = dir.file ("f" + std::to_string (format) + "_" + std::to_string (minor) + ".las");
      writeLas (path, in, format, minor);
      const Bytes raw = readFile (path);
      const std::size_t header = minor <= 2 ? 227 : minor == 3 ? 235 : 375;
      ASSERT_EQ (raw.b.size (), header + 5 * standard[format]);
      EXPECT_EQ (raw.b[25], minor);
      EXPECT_EQ (raw.b[94] | (raw.b[95] << 8), static_cast<int> (header));
      EXPECT_EQ (raw.b[104], format);
      EXPECT_EQ (raw.b[105] | (raw.b[106] << 8), static_cast<int> (standard[format]));

      const pcl::PCLPointCloud2 out = readLas (path);
      ASSERT_EQ (out.width, 5u);
      EXPECT_EQ (fieldNames (out), expectedNames (format));
      for (std::size_t i = 0; i < 5; ++i) {
        EXPECT_NEAR (value (out, "x", i), kX0 + 1.5 * i, 0.5e-4);
        EXPECT_NEAR (value (out, "y", i), kY0 - 2.25 * i, 0.5e-4);
        EXPECT_NEAR (value (out, "z", i), kZ0 + 0.1 * i, 0.5e-4);
        EXPECT_EQ (value (out, "intensity", i), 100.0 * i + 7);
        EXPECT_EQ (value (out, "return_number", i), (i % 3) + 1.0);
        EXPECT_EQ (value (out, "number_of_returns", i), 3);
        EXPECT_EQ (value (out, "classification", i), 2.0 + i);
        // Whole degrees in formats 0–5; steps of 0.006° in 6–10.
        EXPECT_NEAR (value (out, "scan_angle", i), -10.0 + 5 * i, format <= 5 ? 1e-6 : 0.003 + 1e-6);
        EXPECT_EQ (value (out, "user_data", i), 1.0 * i);
        EXPECT_EQ (value (out, "point_source_id", i), 1000.0 + i);
        if (hasGps (format)) {
          EXPECT_EQ (value (out, "gps_time", i), 1.0e5 + 0.123456 * i);
        }
        if (hasRgb (format)) {
          EXPECT_EQ (value (out, "red", i), 256.0 * i + 1);
          EXPECT_EQ (value (out, "green", i), 65535.0 - i);
          EXPECT_EQ (value (out, "blue", i), 3.0 * i);
        }
        if (format == 8 || format == 10) {
          EXPECT_EQ (value (out, "nir", i), 60000.0 - i);
        }
      }
    }
}

TEST (LasWrite, HeaderCountsBoundsAndScale)
{
  ScratchDir dir ("las");
  writeLas (dir.file ("a.las"), richCloud (), 1, 4);
  Bytes raw = readFile (dir.file ("a.las"));
  auto f64 = [&] (std::size_t off) {
    std::uint64_t u = 0;
    for (int k = 7; k >= 0; --k)
      u = (u << 8) | raw.b[off + k];
    double v;
    std::memcpy (&v, &u, 8);
    return v;
  };
  for (int a = 0; a < 3; ++a)
    EXPECT_DOUBLE_EQ (f64 (131 + 8 * a), 1e-4);
  EXPECT_EQ (f64 (155), 500000.0);
  EXPECT_EQ (f64 (163), 4499991.0);
  EXPECT_EQ (f64 (171), 12.0);
  EXPECT_NEAR (f64 (179), kX0 + 6.0, 1e-6); // max x
  EXPECT_NEAR (f64 (187), kX0, 1e-6);       // min x
  EXPECT_EQ (u32At (raw, 96), 375u);        // points right after the header
  EXPECT_EQ (u32At (raw, 107), 5u);         // format 1 in 1.4 keeps the legacy count
  EXPECT_EQ (u32At (raw, 111), 2u);         // returns 1, 2, 3: points 0 and 3, 1 and 4, 2
  EXPECT_EQ (u32At (raw, 115), 2u);
  EXPECT_EQ (u32At (raw, 119), 1u);
  EXPECT_EQ (u32At (raw, 247), 5u);
  writeLas (dir.file ("b.las"), richCloud (), 6, 4);
  raw = readFile (dir.file ("b.las"));
  EXPECT_EQ (u32At (raw, 107), 0u); // formats 6–10 leave the legacy count 0
  EXPECT_EQ (u32At (raw, 247), 5u);
}

TEST (LasWrite, ScaleCoarsensWhenTheRangeNeedsIt)
{
  ScratchDir dir ("las");
  // x spans 1e6 (1e10 units of 1e-4 overflow int32): 1e-3; z spans 3e7: 0.1.
  pcl::PCLPointCloud2 blob;
  const char* names[] = {"x", "y", "z"};
  for (int k = 0; k < 3; ++k) {
    pcl::PCLPointField f;
    f.name = names[k];
    f.offset = 8 * k;
    f.datatype = pcl::PCLPointField::FLOAT64;
    f.count = 1;
    blob.fields.push_back (f);
  }
  const double pts[3][3] = {{0.0, 10.25, -3e7}, {1e6, 10.5, 0.0}, {123456.789, 11.0, 12345.67}};
  blob.width = 3;
  blob.height = 1;
  blob.point_step = 24;
  blob.row_step = 72;
  blob.data.resize (72);
  std::memcpy (blob.data.data (), pts, sizeof (pts));
  writeLas (dir.file ("a.las"), blob, 0, 2);
  const Bytes raw = readFile (dir.file ("a.las"));
  double scale[3];
  for (int a = 0; a < 3; ++a)
    std::memcpy (&scale[a], &raw.b[131 + 8 * a], 8);
  EXPECT_DOUBLE_EQ (scale[0], 1e-3);
  EXPECT_DOUBLE_EQ (scale[1], 1e-4);
  EXPECT_DOUBLE_EQ (scale[2], 1e-1);
  const pcl::PCLPointCloud2 out = readLas (dir.file ("a.las"));
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_NEAR (value (out, "x", i), pts[i][0], 0.5e-3);
    EXPECT_NEAR (value (out, "y", i), pts[i][1], 0.5e-4);
    EXPECT_NEAR (value (out, "z", i), pts[i][2], 0.5e-1);
  }
}

TEST (LasWrite, MissingFieldsAreZero)
{
  ScratchDir dir ("las");
  pcl::PointCloud<pcl::PointXYZ> cloud;
  cloud.push_back (pcl::PointXYZ (1.5f, -2.25f, 3.0f));
  cloud.push_back (pcl::PointXYZ (4.0f, 5.0f, 6.0f));
  pcl::PCLPointCloud2 blob;
  pcl::toPCLPointCloud2 (cloud, blob);
  writeLas (dir.file ("a.las"), blob, 8);
  const pcl::PCLPointCloud2 out = readLas (dir.file ("a.las"));
  ASSERT_EQ (out.width, 2u);
  EXPECT_NEAR (value (out, "x", 0), 1.5, 0.5e-4);
  EXPECT_NEAR (value (out, "y", 0), -2.25, 0.5e-4);
  EXPECT_NEAR (value (out, "z", 1), 6.0, 0.5e-4);
  for (const char* name : {"intensity", "return_number", "classification", "scan_angle", "gps_time", "red", "nir"})
    EXPECT_EQ (value (out, name, 1), 0) << name;
}

TEST (LasWrite, Errors)
{
  ScratchDir dir ("las");
  const pcl::PCLPointCloud2 good = richCloud ();
  const std::string path = dir.file ("a.las");
  expectOutputError ([&] { writeLas (path, good, 11); }, "cannot write");
  expectOutputError ([&] { writeLas (path, good, 6, 2); }, "cannot write");
  expectOutputError ([&] { writeLas (path, good, 0, 5); }, "cannot write");
  expectOutputError ([&] { writeLas (dir.file ("no/such/dir/a.las"), good, 0); }, "cannot write");
  pcl::PCLPointCloud2 no_xyz = good;
  no_xyz.fields[2].name = "w";
  expectOutputError ([&] { writeLas (path, no_xyz, 0); }, "cannot write");
  pcl::PCLPointCloud2 nan = good;
  const double q = std::numeric_limits<double>::quiet_NaN ();
  std::memcpy (nan.data.data () + nan.point_step + 8, &q, 8);
  expectOutputError ([&] { writeLas (path, nan, 0); }, "cannot write");
}

TEST (LasRead, BlobSavesAsPcd)
{
  ScratchDir dir ("las");
  writeLas (dir.file ("a.las"), richCloud (), 10);
  const pcl::PCLPointCloud2 blob = readLas (dir.file ("a.las"));
  ASSERT_EQ (pcl::io::savePCDFile (dir.file ("a.pcd"), blob), 0);
  ASSERT_EQ (
      pcl::io::savePCDFile (dir.file ("b.pcd"), blob, Eigen::Vector4f::Zero (), Eigen::Quaternionf::Identity (), true),
      0);
  pcl::PCLPointCloud2 ascii, binary;
  ASSERT_EQ (pcl::io::loadPCDFile (dir.file ("a.pcd"), ascii), 0);
  ASSERT_EQ (pcl::io::loadPCDFile (dir.file ("b.pcd"), binary), 0);
  ASSERT_EQ (ascii.width, 5u);
  ASSERT_EQ (binary.width, 5u);
  EXPECT_EQ (fieldNames (binary), expectedNames (10));
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_EQ (value (binary, "x", i), value (blob, "x", i));
    EXPECT_EQ (value (binary, "gps_time", i), value (blob, "gps_time", i));
    EXPECT_EQ (value (binary, "scan_angle", i), value (blob, "scan_angle", i));
    EXPECT_EQ (value (binary, "nir", i), 60000.0 - i);
    EXPECT_NEAR (value (ascii, "x", i), value (blob, "x", i), 0.1); // PCL writes 8 digits
    EXPECT_EQ (value (ascii, "intensity", i), 100.0 * i + 7);
    EXPECT_EQ (value (ascii, "point_source_id", i), 1000.0 + i);
    EXPECT_EQ (value (ascii, "nir", i), 60000.0 - i);
  }
}

// ---------------------------------------------------------------- malformed files

TEST (LasMalformed, MissingFile)
{
  ScratchDir dir ("las");
  EXPECT_LAS_ERROR (dir.file ("none.las"), "no such file");
}

namespace
{
/** A malformed file: its name, its bytes and what the InputError must say. */
struct MalformedFile
{
  std::string name;
  Bytes bytes;
  std::string needle;
};

/** Every file, written to dir, must be refused with its message. */
void
expectRefused (const ScratchDir& dir, const std::vector<MalformedFile>& files)
{
  for (const MalformedFile& m : files) {
    SCOPED_TRACE (m.name);
    writeFile (dir.file (m.name), m.bytes);
    EXPECT_LAS_ERROR (dir.file (m.name), m.needle);
  }
}

/** 500 corruptions of valid (corrupt is given the iteration): each must be read, and then
  * hold its points and pass check, or be refused with an InputError; some of both. */
void
expectReadOrRefused (const ScratchDir& dir, const Bytes& valid, const std::function<void (Bytes&, int)>& corrupt,
                     const std::function<void (const pcl::PCLPointCloud2&, const Bytes&)>& check)
{
  int read = 0, refused = 0;
  for (int it = 0; it < 500; ++it) {
    Bytes f = valid;
    corrupt (f, it);
    writeFile (dir.file ("a.las"), f);
    try {
      const pcl::PCLPointCloud2 blob = readLas (dir.file ("a.las"));
      EXPECT_EQ (blob.data.size (), static_cast<std::size_t> (blob.width) * blob.point_step);
      check (blob, f);
      ++read;
    }
    catch (const InputError&) {
      ++refused;
    }
  }
  EXPECT_GT (read, 0);
  EXPECT_GT (refused, 0);
}

/** validFormat1 () with change made to it. */
Bytes
format1With (const std::function<void (Bytes&)>& change)
{
  Bytes f = validFormat1 ();
  change (f);
  return f;
}

/** A LAS 1.minor header of format 0 and no points, cut or padded to size bytes. */
Bytes
headerOfSize (int minor, std::size_t size)
{
  Bytes h = lasHeader (minor, 0, 20, 0, 0, {1, 1, 1}, {0, 0, 0});
  h.b.resize (size);
  return h;
}

/** One header field got wrong in several ways. */
struct MalformedHeader
{
  const char* name;
  std::vector<MalformedFile> files;
};

void
PrintTo (const MalformedHeader& c, std::ostream* os)
{
  *os << c.name;
}

std::vector<MalformedHeader>
malformedHeaders ()
{
  const double nan = std::numeric_limits<double>::quiet_NaN (), inf = std::numeric_limits<double>::infinity ();
  // A 1.2-sized header in a file that says 1.4.
  Bytes small14 = lasHeader (4, 0, 20, 0, 0, {1, 1, 1}, {0, 0, 0});
  small14.u16 (94, 227);
  small14.u32 (96, 227);
  Bytes huge64 = lasHeader (4, 6, 30, 0, std::uint64_t (1) << 62, {1, 1, 1}, {0, 0, 0});
  huge64.append (45, 0); // one and a half records
  return {
      {"NoSignature",
       {{"a.las", format1With ([] (Bytes& f) { std::memcpy (f.b.data (), "LASX", 4); }),
         "not a LAS file (no LASF signature)"},
        {"empty.las", Bytes (), "no LASF signature"},
        {"three.las", Bytes{{'L', 'A', 'S'}}, "no LASF signature"}}},
      {"UnsupportedVersion",
       {{"a.las", format1With ([] (Bytes& f) {
           f.u8 (24, 2);
           f.u8 (25, 0);
         }),
         "unsupported LAS version 2.0 (versions 1.0 to 1.4 are accepted)"},
        {"b.las", format1With ([] (Bytes& f) { f.u8 (25, 5); }), "unsupported LAS version 1.5"}}},
      {"ShorterThanTheHeader",
       {{"a.las", headerOfSize (4, 300), "truncated LAS header (the file has 300 bytes, a LAS 1.4 header needs 375)"},
        {"b.las", headerOfSize (3, 230), "truncated LAS header"},
        {"c.las", headerOfSize (3, 20), "truncated LAS header"}}},
      {"HeaderSizeFieldTooSmall",
       {{"a.las", format1With ([] (Bytes& f) { f.u16 (94, 200); }), "invalid LAS header size 200"},
        {"b.las", small14, "invalid LAS header size 227"}}},
      {"OffsetToPointData",
       {{"a.las", format1With ([] (Bytes& f) { f.u32 (96, 100000); }),
         "invalid offset to point data 100000 (beyond the end"},
        {"b.las", format1With ([] (Bytes& f) { f.u32 (96, 0xffffffffu); }), "invalid offset to point data 4294967295"},
        {"c.las", format1With ([] (Bytes& f) { f.u32 (96, 100); }), "invalid offset to point data 100 (inside"}}},
      {"HugeLegacyCountWithAShortBody",
       {{"a.las", format1With ([] (Bytes& f) { f.u32 (107, 0xffffffffu); }),
         "truncated LAS data (the header announces 4294967295 points, the file holds 2)"}}},
      {"Huge64BitCountWithAShortBody",
       {{"a.las", huge64, "truncated LAS data (the header announces 4611686018427387904 points, the file holds 1)"},
        {"b.las", lasHeader (4, 0, 20, 0, ~std::uint64_t (0), {1, 1, 1}, {0, 0, 0}), "the file holds 0"}}},
      {"RecordLengthShorterThanTheFormat",
       {{"a.las", format1With ([] (Bytes& f) { f.u16 (105, 27); }),
         "point data record length 27 is shorter than the 28 bytes of point format 1"},
        {"b.las", format1With ([] (Bytes& f) { f.u16 (105, 0); }), "point data record length 0"}}},
      {"UnknownPointFormat",
       {{"a.las", format1With ([] (Bytes& f) { f.u8 (104, 11); }),
         "unsupported point data format 11 (formats 0 to 10 are supported)"},
        {"b.las", format1With ([] (Bytes& f) { f.u8 (104, 63); }), "unsupported point data format 63"}}},
      {"CompressedLaz",
       {{"a.las", format1With ([] (Bytes& f) { f.u8 (104, 0x80 | 1); }), // what LASzip writes
         "LAZ (compressed LAS) is not supported; decompress it first (laszip -i"},
        {"b.las", format1With ([] (Bytes& f) { f.u8 (104, 0x40 | 6); }), "LAZ (compressed LAS) is not supported"},
        // A .laz name is refused whatever it holds (here a valid uncompressed file).
        {"c.laz", validFormat1 (), "LAZ (compressed LAS) is not supported"},
        {"d.LAZ", validFormat1 (), "pdal translate"}}},
      {"BadScaleOrOffset",
       {{"a.las", format1With ([] (Bytes& f) { f.f64 (139, 0.0); }), "invalid y scale factor 0"},
        {"b.las", format1With ([nan] (Bytes& f) { f.f64 (131, nan); }), "invalid x scale factor"},
        {"c.las", format1With ([inf] (Bytes& f) { f.f64 (147, inf); }), "invalid z scale factor"},
        {"d.las", format1With ([inf] (Bytes& f) { f.f64 (171, -inf); }), "invalid z offset"}}},
  };
}

class LasMalformedHeader : public ::testing::TestWithParam<MalformedHeader>
{};
} // namespace

TEST_P (LasMalformedHeader, IsRefused)
{
  ScratchDir dir ("las");
  expectRefused (dir, GetParam ().files);
}

INSTANTIATE_TEST_SUITE_P (LasMalformed, LasMalformedHeader, ::testing::ValuesIn (malformedHeaders ()),
                          [] (const ::testing::TestParamInfo<MalformedHeader>& info) { return info.param.name; });

TEST (LasMalformed, EveryTruncationIsAnInputError)
{
  ScratchDir dir ("las");
  const Bytes full = validFormat1 ();
  for (std::size_t n = 0; n < full.b.size (); ++n) {
    Bytes cut;
    cut.b.assign (full.b.begin (), full.b.begin () + n);
    writeFile (dir.file ("a.las"), cut);
    try {
      readLas (dir.file ("a.las"));
      ADD_FAILURE () << "a file cut to " << n << " bytes was read";
    }
    catch (const InputError&) {
    }
  }
}

TEST (LasMalformed, CorruptedBytesNeverEscapeInputError)
{
  ScratchDir dir ("las");
  const pcl::PCLPointCloud2 rich = richCloud ();
  writeLas (dir.file ("src.las"), rich, 10);
  const Bytes valid = readFile (dir.file ("src.las"));
  std::mt19937 rng (7);
  std::uniform_int_distribution<std::size_t> header_pos (0, 374), any_pos (0, valid.b.size () - 1);
  std::uniform_int_distribution<int> byte (0, 255), flips (1, 4);
  expectReadOrRefused (
      dir, valid,
      [&] (Bytes& f, int it) {
        const int k = flips (rng);
        for (int j = 0; j < k; ++j)
          f.b[(it % 4 == 0) ? any_pos (rng) : header_pos (rng)] = static_cast<std::uint8_t> (byte (rng));
        if (it % 5 == 0)
          f.b.resize (any_pos (rng));
      },
      [] (const pcl::PCLPointCloud2& blob, const Bytes& f) {
        EXPECT_LE (static_cast<std::size_t> (blob.width) * 20, f.b.size ());
      });
}

// ---------------------------------------------------------------- extra bytes

namespace
{
struct FieldSpec
{
  const char* name;
  std::uint8_t datatype;
  std::uint32_t count;
};

/** A zeroed blob of n points with the given fields, packed in order. */
pcl::PCLPointCloud2
makeBlob (const std::vector<FieldSpec>& specs, std::uint32_t n)
{
  pcl::PCLPointCloud2 blob;
  std::uint32_t step = 0;
  for (const FieldSpec& s : specs) {
    pcl::PCLPointField f;
    f.name = s.name;
    f.offset = step;
    f.datatype = s.datatype;
    f.count = s.count;
    blob.fields.push_back (f);
    step += pcl::getFieldSize (s.datatype) * s.count;
  }
  blob.width = n;
  blob.height = 1;
  blob.point_step = step;
  blob.row_step = step * n;
  blob.data.assign (blob.row_step, 0);
  return blob;
}

template <typename T>
void
set (pcl::PCLPointCloud2& blob, const std::string& name, std::size_t i, T v, std::uint32_t k = 0)
{
  const pcl::PCLPointField* f = blobField (blob, name);
  ASSERT_NE (f, nullptr) << name;
  ASSERT_EQ (pcl::getFieldSize (f->datatype), static_cast<int> (sizeof (T))) << name;
  std::memcpy (blob.data.data () + i * blob.point_step + f->offset + k * sizeof (T), &v, sizeof (T));
}

/** Field name of point i as a T, its bytes as they are (the field must be a T). */
template <typename T>
T
get (const pcl::PCLPointCloud2& blob, const std::string& name, std::size_t i)
{
  T v{};
  const pcl::PCLPointField* f = blobField (blob, name);
  if (!f || pcl::getFieldSize (f->datatype) != static_cast<int> (sizeof (T))) {
    ADD_FAILURE () << "no field " << name << " of " << sizeof (T) << " bytes";
    return v;
  }
  std::memcpy (&v, blob.data.data () + i * blob.point_step + f->offset, sizeof (T));
  return v;
}

float
floatFromBits (std::uint32_t bits)
{
  float v;
  std::memcpy (&v, &bits, 4);
  return v;
}

std::uint32_t
bitsOf (float v)
{
  std::uint32_t u;
  std::memcpy (&u, &v, 4);
  return u;
}

std::uint64_t
bitsOf (double v)
{
  std::uint64_t u;
  std::memcpy (&u, &v, 8);
  return u;
}

const std::uint32_t kNanBits = 0x7fc0abcdu; // a quiet NaN with a payload

/** Four points: x y z, the standard intensity and the extra label (UINT32), group
  * (INT32), u v w (FLOAT32, with NaNs and an infinity) and score (FLOAT64, one NaN). */
pcl::PCLPointCloud2
extraCloud ()
{
  using F = pcl::PCLPointField;
  pcl::PCLPointCloud2 blob = makeBlob ({{"x", F::FLOAT64, 1},
                                        {"y", F::FLOAT64, 1},
                                        {"z", F::FLOAT64, 1},
                                        {"label", F::UINT32, 1},
                                        {"intensity", F::UINT16, 1},
                                        {"group", F::INT32, 1},
                                        {"u", F::FLOAT32, 1},
                                        {"v", F::FLOAT32, 1},
                                        {"w", F::FLOAT32, 1},
                                        {"score", F::FLOAT64, 1}},
                                       4);
  for (std::size_t i = 0; i < 4; ++i) {
    set<double> (blob, "x", i, kX0 + i);
    set<double> (blob, "y", i, kY0 - i);
    set<double> (blob, "z", i, kZ0 + 0.5 * i);
    set<std::uint16_t> (blob, "intensity", i, static_cast<std::uint16_t> (10 * i));
    set<std::uint32_t> (blob, "label", i, 4000000000u + static_cast<std::uint32_t> (i));
    set<std::int32_t> (blob, "group", i, -2000000000 + static_cast<std::int32_t> (i));
    set<float> (blob, "u", i, i == 1 ? std::numeric_limits<float>::quiet_NaN () : 0.25f * i);
    set<float> (blob, "v", i, i == 2 ? floatFromBits (kNanBits) : -1.5f * i);
    set<float> (blob, "w", i, i == 3 ? -std::numeric_limits<float>::infinity () : 1e-30f * i);
    set<double> (blob, "score", i, i == 0 ? std::numeric_limits<double>::quiet_NaN () : 1e300 / i);
  }
  return blob;
}

std::string
textAt (const Bytes& raw, std::size_t off, std::size_t size)
{
  std::string s (reinterpret_cast<const char*> (raw.b.data () + off), size);
  return s.substr (0, s.find ('\0'));
}

/** LAS 1.2 format 1 with the given record length, an Extra Bytes record with the given
  * body and two zeroed points. */
Bytes
withExtraBytes (const Bytes& body, int record_length)
{
  Bytes f = lasHeader (2, 1, record_length, 2, 0, {1, 1, 1}, {0, 0, 0});
  const Bytes v = vlr ("LASF_Spec", 4, body);
  f.u32 (96, static_cast<std::uint32_t> (227 + v.b.size ()));
  f.u32 (100, 1);
  f.append (v);
  f.append (2 * record_length, 0);
  return f;
}
} // namespace

TEST (LasRead, ExtraBytesDescribedDimensions)
{
  ScratchDir dir ("las");
  // Format 6 (30 bytes), then a scaled int16 (2), 3 undocumented bytes, a uchar (1), a
  // deprecated pair of ushorts (4), a float (4), a longlong (8): 52 bytes, and 2 that
  // no descriptor covers.
  Bytes body;
  body.append (descriptor (4, 0x08 | 0x10, "height above", 0.01, 5.0));
  body.append (descriptor (0, 3, "pad"));
  body.append (descriptor (1, 0, "x"));
  body.append (descriptor (13, 0, "pair"));
  body.append (descriptor (9, 0, ""));
  body.append (descriptor (8, 0x01, "big")); // a no-data value is not applied
  Bytes f = lasHeader (4, 6, 54, 0, 2, {1, 1, 1}, {0, 0, 0});
  const Bytes projection = vlr ("LASF_Projection", 2112, Bytes::filled (10, 0x11));
  const Bytes extra = vlr ("LASF_Spec", 4, body);
  f.u32 (96, static_cast<std::uint32_t> (375 + projection.b.size () + extra.b.size ()));
  f.u32 (100, 2);
  f.append (projection);
  f.append (extra);
  const std::int16_t raw[2] = {-250, 1000};
  for (int i = 0; i < 2; ++i) {
    Bytes r;
    r.i32 (0, 10 + i);
    r.u8 (16, 2);
    r.i16 (30, raw[i]);
    for (int k = 32; k < 35; ++k)
      r.u8 (k, 0xee);
    r.u8 (35, static_cast<std::uint8_t> (200 + i));
    r.u32 (36, 0xddddddddu);
    r.u32 (40, i == 0 ? bitsOf (1.25f) : kNanBits);
    r.put (44, static_cast<std::uint64_t> (-(std::int64_t (1) << 40) + i), 8);
    r.u16 (52, 0xbbbb);
    ASSERT_EQ (r.b.size (), 54u);
    f.append (r);
  }
  writeFile (dir.file ("a.las"), f);

  const pcl::PCLPointCloud2 blob = readLas (dir.file ("a.las"));
  ASSERT_EQ (blob.width, 2u);
  std::vector<std::string> names = expectedNames (6);
  for (const char* n : {"height_above", "x_2", "extra_4", "big"})
    names.push_back (n);
  EXPECT_EQ (fieldNames (blob), names);
  using F = pcl::PCLPointField;
  EXPECT_EQ (blobField (blob, "height_above")->datatype, F::FLOAT64);
  EXPECT_EQ (blobField (blob, "height_above")->offset, 44u);
  EXPECT_EQ (blobField (blob, "x_2")->datatype, F::UINT8);
  EXPECT_EQ (blobField (blob, "x_2")->offset, 52u);
  EXPECT_EQ (blobField (blob, "extra_4")->datatype, F::FLOAT32);
  EXPECT_EQ (blobField (blob, "big")->datatype, F::FLOAT64);
  EXPECT_EQ (blob.point_step, 65u);
  EXPECT_EQ (blob.data.size (), 130u);

  EXPECT_DOUBLE_EQ (get<double> (blob, "height_above", 0), 2.5);
  EXPECT_DOUBLE_EQ (get<double> (blob, "height_above", 1), 15.0);
  EXPECT_EQ (get<std::uint8_t> (blob, "x_2", 0), 200);
  EXPECT_EQ (get<std::uint8_t> (blob, "x_2", 1), 201);
  EXPECT_EQ (get<float> (blob, "extra_4", 0), 1.25f);
  EXPECT_EQ (bitsOf (get<float> (blob, "extra_4", 1)), kNanBits);
  EXPECT_EQ (get<double> (blob, "big", 0), -1099511627776.0);
  EXPECT_EQ (get<double> (blob, "big", 1), -1099511627775.0);
  EXPECT_EQ (value (blob, "x", 1), 11);
  EXPECT_EQ (value (blob, "classification", 1), 2);
}

TEST (LasRead, ExtraBytesScaleOrOffsetAloneInVersion12)
{
  ScratchDir dir ("las");
  Bytes body;
  body.append (descriptor (3, 0x10, "offset only", 0.0, 100.0)); // scale 1
  body.append (descriptor (6, 0x08, "scale_only", 0.5, 7.0));    // offset 0
  body.append (descriptor (2, 0, "small"));
  Bytes f = withExtraBytes (body, 28 + 2 + 4 + 1);
  f.u16 (227 + 54 + 192 * 3 + 28, 65535);
  f.i32 (227 + 54 + 192 * 3 + 30, -7);
  f.u8 (227 + 54 + 192 * 3 + 34, static_cast<std::uint8_t> (-128));
  writeFile (dir.file ("a.las"), f);
  const pcl::PCLPointCloud2 blob = readLas (dir.file ("a.las"));
  ASSERT_EQ (blob.width, 2u);
  EXPECT_EQ (blob.fields.size (), expectedNames (1).size () + 3);
  EXPECT_EQ (get<double> (blob, "offset_only", 0), 65635.0);
  EXPECT_EQ (get<double> (blob, "offset_only", 1), 100.0);
  EXPECT_EQ (get<double> (blob, "scale_only", 0), -3.5);
  EXPECT_EQ (blobField (blob, "small")->datatype, pcl::PCLPointField::INT8);
  EXPECT_EQ (get<std::int8_t> (blob, "small", 0), -128);
  EXPECT_EQ (get<std::int8_t> (blob, "small", 1), 0);
}

TEST (LasWrite, ExtraBytesRoundTrip)
{
  ScratchDir dir ("las");
  const pcl::PCLPointCloud2 in = extraCloud ();
  const std::vector<std::string> extras = {"label", "group", "u", "v", "w", "score"};
  const std::uint8_t las_types[] = {5, 6, 9, 9, 9, 10};
  const std::size_t standard[] = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};
  const int cases[][2] = {{1, 2}, {1, 4}, {6, 4}, {7, 4}};
  for (const auto& c : cases) {
    const int format = c[0], minor = c[1];
    SCOPED_TRACE ("format " + std::to_string (format) + ", LAS 1." + std::to_string (minor));
    const std::string path = dir.file ("f" + std::to_string (format) + "_" + std::to_string (minor) + ".las");
    writeLas (path, in, format, minor);

    const Bytes raw = readFile (path);
    const std::size_t header = minor <= 2 ? 227 : 375, record = standard[format] + 4 + 4 + 3 * 4 + 8;
    EXPECT_EQ (u32At (raw, 100), 1u); // one variable length record
    EXPECT_EQ (u32At (raw, 96), header + 54 + 6 * 192);
    EXPECT_EQ (u16At (raw, 105), record);
    ASSERT_EQ (raw.b.size (), header + 54 + 6 * 192 + 4 * record);
    EXPECT_EQ (textAt (raw, header + 2, 16), "LASF_Spec");
    EXPECT_EQ (u16At (raw, header + 18), 4);
    EXPECT_EQ (u16At (raw, header + 20), 6 * 192);
    for (std::size_t k = 0; k < extras.size (); ++k) {
      const std::size_t d = header + 54 + 192 * k;
      EXPECT_EQ (raw.b[d + 2], las_types[k]) << extras[k];
      EXPECT_EQ (raw.b[d + 3], 0) << extras[k]; // no options
      EXPECT_EQ (textAt (raw, d + 4, 32), extras[k]);
    }

    const pcl::PCLPointCloud2 out = readLas (path);
    ASSERT_EQ (out.width, 4u);
    std::vector<std::string> names = expectedNames (format);
    names.insert (names.end (), extras.begin (), extras.end ());
    EXPECT_EQ (fieldNames (out), names);
    using F = pcl::PCLPointField;
    EXPECT_EQ (blobField (out, "label")->datatype, F::UINT32);
    EXPECT_EQ (blobField (out, "group")->datatype, F::INT32);
    EXPECT_EQ (blobField (out, "v")->datatype, F::FLOAT32);
    EXPECT_EQ (blobField (out, "score")->datatype, F::FLOAT64);
    for (std::size_t i = 0; i < 4; ++i) {
      EXPECT_NEAR (value (out, "x", i), kX0 + i, 0.5e-4);
      EXPECT_NEAR (value (out, "z", i), kZ0 + 0.5 * i, 0.5e-4);
      EXPECT_EQ (value (out, "intensity", i), 10.0 * i);
      EXPECT_EQ (get<std::uint32_t> (out, "label", i), get<std::uint32_t> (in, "label", i));
      EXPECT_EQ (get<std::int32_t> (out, "group", i), get<std::int32_t> (in, "group", i));
      for (const char* n : {"u", "v", "w"})
        EXPECT_EQ (bitsOf (get<float> (out, n, i)), bitsOf (get<float> (in, n, i))) << n << " " << i;
      EXPECT_EQ (bitsOf (get<double> (out, "score", i)), bitsOf (get<double> (in, "score", i))) << i;
    }
    EXPECT_TRUE (std::isnan (get<float> (out, "u", 1)));
    EXPECT_TRUE (std::isnan (get<double> (out, "score", 0)));

    // What readLas gives writes again as the same file.
    writeLas (path + ".again.las", out, format, minor);
    EXPECT_EQ (readFile (path + ".again.las").b, raw.b);
  }
}

TEST (LasWrite, ChosenExtraFieldsAndArrays)
{
  ScratchDir dir ("las");
  using F = pcl::PCLPointField;
  pcl::PCLPointCloud2 blob = makeBlob ({{"x", F::FLOAT32, 1},
                                        {"y", F::FLOAT32, 1},
                                        {"z", F::FLOAT32, 1},
                                        {"_", F::UINT8, 4},
                                        {"normal", F::FLOAT32, 3},
                                        {"gps_time", F::FLOAT64, 1},
                                        {"label", F::UINT16, 1},
                                        {"flag", F::INT8, 1},
                                        {"tag", F::UINT8, 1},
                                        {"depth", F::INT16, 1}},
                                       3);
  for (std::size_t i = 0; i < 3; ++i) {
    set<float> (blob, "x", i, 1.0f * i);
    for (std::uint32_t k = 0; k < 3; ++k)
      set<float> (blob, "normal", i, 0.5f * k - i, k);
    set<double> (blob, "gps_time", i, 9.0);
    set<std::uint16_t> (blob, "label", i, static_cast<std::uint16_t> (60000 + i));
    set<std::int8_t> (blob, "flag", i, static_cast<std::int8_t> (-1 - static_cast<int> (i)));
    set<std::uint8_t> (blob, "tag", i, static_cast<std::uint8_t> (250 + i));
    set<std::int16_t> (blob, "depth", i, static_cast<std::int16_t> (-30000 + static_cast<int> (i)));
  }

  // Every non-standard field but the padding; gps_time is standard (format 0 has no
  // room for it) and the array gives one dimension per element.
  writeLas (dir.file ("all.las"), blob, 0, 2);
  pcl::PCLPointCloud2 out = readLas (dir.file ("all.las"));
  std::vector<std::string> names = expectedNames (0);
  for (const char* n : {"normal_0", "normal_1", "normal_2", "label", "flag", "tag", "depth"})
    names.push_back (n);
  EXPECT_EQ (fieldNames (out), names);
  EXPECT_EQ (blobField (out, "label")->datatype, F::UINT16);
  EXPECT_EQ (blobField (out, "flag")->datatype, F::INT8);
  EXPECT_EQ (blobField (out, "tag")->datatype, F::UINT8);
  EXPECT_EQ (blobField (out, "depth")->datatype, F::INT16);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ (get<float> (out, "normal_0", i), -1.0f * i);
    EXPECT_EQ (get<float> (out, "normal_2", i), 1.0f - i);
    EXPECT_EQ (get<std::uint16_t> (out, "label", i), 60000 + i);
    EXPECT_EQ (get<std::int8_t> (out, "flag", i), -1 - static_cast<int> (i));
    EXPECT_EQ (get<std::uint8_t> (out, "tag", i), 250 + i);
    EXPECT_EQ (get<std::int16_t> (out, "depth", i), -30000 + static_cast<int> (i));
  }

  const std::vector<std::string> chosen = {"tag", "normal"};
  writeLas (dir.file ("chosen.las"), blob, 6, 4, &chosen);
  out = readLas (dir.file ("chosen.las"));
  names = expectedNames (6);
  for (const char* n : {"tag", "normal_0", "normal_1", "normal_2"})
    names.push_back (n);
  EXPECT_EQ (fieldNames (out), names);
  EXPECT_EQ (get<std::uint8_t> (out, "tag", 2), 252);
  EXPECT_EQ (get<double> (out, "gps_time", 2), 9.0);

  // None: the file has no variable length record and standard records.
  const std::vector<std::string> none;
  writeLas (dir.file ("none.las"), blob, 6, 4, &none);
  const Bytes raw = readFile (dir.file ("none.las"));
  EXPECT_EQ (u32At (raw, 96), 375u);
  EXPECT_EQ (u32At (raw, 100), 0u);
  EXPECT_EQ (u16At (raw, 105), 30);
  EXPECT_EQ (fieldNames (readLas (dir.file ("none.las"))), expectedNames (6));
}

TEST (LasWrite, ExtraFieldErrors)
{
  ScratchDir dir ("las");
  using F = pcl::PCLPointField;
  const std::string path = dir.file ("a.las");
  const std::string name31 (31, 'n'), name32 (32, 'n');
  pcl::PCLPointCloud2 blob =
      makeBlob ({{"x", F::FLOAT64, 1}, {"y", F::FLOAT64, 1}, {"z", F::FLOAT64, 1}, {"label", F::UINT32, 1}}, 2);
  blob.fields[3].name = name31;
  writeLas (path, blob); // 31 characters fit
  EXPECT_EQ (fieldNames (readLas (path)).back (), name31);
  blob.fields[3].name = name32;
  expectOutputError ([&] { writeLas (path, blob); },
                     "cannot write LAS: the extra bytes name '" + name32 + "' is longer than 31 characters");
  // Elements of an array are named name_k: 29 characters + "_0" is too long for 31.
  blob.fields[3].name = std::string (30, 'a');
  blob.fields[3].datatype = F::UINT16;
  blob.fields[3].count = 2;
  expectOutputError ([&] { writeLas (path, blob); }, "longer than 31 characters");
  blob.fields[3].name = "label";
  blob.fields[3].datatype = F::UINT32;
  blob.fields[3].count = 1;

  const std::vector<std::string> missing = {"nope"}, standard = {"intensity"}, twice = {"label", "label"};
  pcl::PCLPointCloud2 with_intensity = blob;
  with_intensity.fields.push_back (with_intensity.fields[0]);
  with_intensity.fields.back ().name = "intensity";
  expectOutputError ([&] { writeLas (path, blob, 6, 4, &missing); }, "cannot write LAS: no field 'nope'");
  expectOutputError ([&] { writeLas (path, with_intensity, 6, 4, &standard); },
                     "cannot write LAS: 'intensity' is a standard LAS field");
  expectOutputError ([&] { writeLas (path, blob, 6, 4, &twice); }, "two extra bytes dimensions are named 'label'");
  pcl::PCLPointCloud2 clash = blob; // label (count 2) gives label_1, as does the field label_1
  clash.fields[3].datatype = F::UINT16;
  clash.fields[3].count = 2;
  clash.fields.push_back (clash.fields[3]);
  clash.fields.back ().name = "label_1";
  clash.fields.back ().count = 1;
  expectOutputError ([&] { writeLas (path, clash); }, "two extra bytes dimensions are named 'label_1'");
  pcl::PCLPointCloud2 outside = blob;
  outside.fields[3].count = 4;
  expectOutputError ([&] { writeLas (path, outside); },
                     "cannot write LAS: field 'label' lies beyond the 28-byte point");
  pcl::PCLPointCloud2 unknown = blob;
  unknown.fields[3].datatype = 0;
  expectOutputError ([&] { writeLas (path, unknown); }, "field 'label' has the datatype 0");
  pcl::PCLPointCloud2 wide = blob; // 400 dimensions: more than one Extra Bytes record holds
  wide.fields[3].datatype = F::UINT8;
  wide.fields[3].count = 400;
  wide.point_step = 24 + 400;
  wide.row_step = 2 * wide.point_step;
  wide.data.assign (wide.row_step, 0);
  expectOutputError ([&] { writeLas (path, wide); }, "do not fit one record (at most 341)");
}

TEST (LasMalformed, VariableLengthRecordBeyondThePointData)
{
  ScratchDir dir ("las");
  Bytes f = validFormat1 ();
  Bytes v = vlr ("LASF_Projection", 2112, Bytes::filled (6, 0));
  v.u16 (20, 100); // announces 100 bytes; 6 remain before the points
  f.b.insert (f.b.begin () + 227, v.b.begin (), v.b.end ());
  f.u32 (96, 227 + 60);
  f.u32 (100, 1);
  // One more record than the space before the points holds.
  Bytes two = f;
  two.u16 (227 + 20, 6);
  two.u32 (100, 2);
  expectRefused (dir, {{"a.las", f,
                        "invalid variable length record 1 of 1 (its 100 bytes from byte 281 run past the point data "
                        "at byte 287)"},
                       {"b.las", two, "truncated variable length record 2 of 2 (its 54-byte header at byte 287"},
                       // A hostile count with no space at all.
                       {"c.las", format1With ([] (Bytes& g) { g.u32 (100, 0xffffffffu); }),
                        "truncated variable length record 1 of 4294967295"}});
}

TEST (LasMalformed, ExtraBytesNeedMoreThanTheRecordHas)
{
  ScratchDir dir ("las");
  Bytes body;
  body.append (descriptor (10, 0, "a"));
  body.append (descriptor (3, 0, "b"));
  expectRefused (
      dir,
      {{"a.las", withExtraBytes (body, 36), "corrupt Extra Bytes record (dimensions need 10 bytes, records have 8)"},
       // Undocumented and deprecated dimensions count too.
       {"b.las", withExtraBytes (descriptor (0, 9, "pad"), 36), "dimensions need 9 bytes, records have 8"},
       {"c.las", withExtraBytes (descriptor (30, 0, "triple"), 28 + 23), "dimensions need 24 bytes, records have 23"},
       {"d.las", withExtraBytes (descriptor (1, 0, "a"), 28), "dimensions need 1 bytes, records have 0"}});
  // Exactly enough is fine.
  writeFile (dir.file ("e.las"), withExtraBytes (body, 38));
  EXPECT_EQ (readLas (dir.file ("e.las")).fields.size (), expectedNames (1).size () + 2);
}

TEST (LasMalformed, ExtraBytesDescriptorsNotAWholeNumber)
{
  ScratchDir dir ("las");
  Bytes body = descriptor (1, 0, "a");
  body.append (100, 0);
  expectRefused (dir, {{"a.las", withExtraBytes (body, 29),
                        "corrupt Extra Bytes record (its 292 bytes are not a whole number of 192-byte descriptors)"},
                       {"b.las", withExtraBytes (Bytes::filled (191, 0), 29), "its 191 bytes are not a whole number"}});
  // An empty record describes nothing.
  writeFile (dir.file ("c.las"), withExtraBytes (Bytes (), 29));
  EXPECT_EQ (fieldNames (readLas (dir.file ("c.las"))), expectedNames (1));
}

TEST (LasMalformed, ExtraBytesBadDescriptors)
{
  ScratchDir dir ("las");
  const double nan = std::numeric_limits<double>::quiet_NaN (), inf = std::numeric_limits<double>::infinity ();
  // Two Extra Bytes records.
  Bytes two = withExtraBytes (descriptor (1, 0, "a"), 40);
  const Bytes second = vlr ("LASF_Spec", 4, descriptor (1, 0, "b"));
  two.b.insert (two.b.begin () + 227, second.b.begin (), second.b.end ());
  two.u32 (96, static_cast<std::uint32_t> (227 + 2 * second.b.size ()));
  two.u32 (100, 2);
  expectRefused (dir,
                 {{"a.las", withExtraBytes (descriptor (31, 0, "a"), 40),
                   "corrupt Extra Bytes record (dimension 1 has the unknown data type 31)"},
                  {"b.las", withExtraBytes (descriptor (4, 0x08, "h", nan), 40),
                   "corrupt Extra Bytes record (dimension h has the scale"},
                  {"c.las", withExtraBytes (descriptor (4, 0x08, "h", 0.0), 40),
                   "has the scale 0; it must be finite and non-zero"},
                  {"d.las", withExtraBytes (descriptor (4, 0x10, "h", 0.0, inf), 40), "dimension h has the offset inf"},
                  {"f.las", two, "corrupt Extra Bytes record (the file has more than one)"}});
  // Without the option bits, the scale and offset are not looked at.
  writeFile (dir.file ("e.las"), withExtraBytes (descriptor (4, 0x00, "h", 0.0, std::nan ("")), 40));
  EXPECT_EQ (blobField (readLas (dir.file ("e.las")), "h")->datatype, pcl::PCLPointField::INT16);
}

TEST (LasMalformed, CorruptedExtraBytesNeverEscapeInputError)
{
  ScratchDir dir ("las");
  writeLas (dir.file ("src.las"), extraCloud (), 7);
  const Bytes valid = readFile (dir.file ("src.las"));
  const std::size_t points = u32At (valid, 96);
  std::mt19937 rng (11);
  std::uniform_int_distribution<std::size_t> vlr_pos (375, points - 1), any_pos (0, valid.b.size () - 1);
  std::uniform_int_distribution<int> byte (0, 255), flips (1, 4);
  expectReadOrRefused (
      dir, valid,
      [&] (Bytes& f, int it) {
        const int k = flips (rng);
        for (int j = 0; j < k; ++j) {
          // Mostly the type, options and size bytes of the descriptors and the record header.
          std::size_t pos = vlr_pos (rng);
          if (it % 3 == 0)
            pos = 375 + 54 + 192 * (pos % 6) + 2 + (pos % 2);
          else if (it % 3 == 1)
            pos = 375 + 18 + pos % 4;
          f.b[pos] = static_cast<std::uint8_t> (byte (rng));
        }
        if (it % 7 == 0)
          f.b.resize (any_pos (rng));
      },
      [] (const pcl::PCLPointCloud2& blob, const Bytes&) {
        for (const auto& field : blob.fields)
          EXPECT_LE (field.offset + pcl::getFieldSize (field.datatype), blob.point_step) << field.name;
      });
}
