/*
 * The loaders on hostile and malformed files: every size a header announces is checked
 * against the file without overflow before anything is allocated, malformed rows are
 * errors naming their line, non-regular files are refused without being opened, and
 * coordinates outside what the single-precision analysis can measure are refused with
 * a hint. Also the verdicts that depend on the whole cloud (outliers, point order).
 */
#include <gtest/gtest.h>

#include "tool_runner.h"

#include <pcl_subsym/io/cloud_io.h>

#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <numeric>
#include <random>
#include <sstream>

#include <sys/stat.h>

using namespace pcl_subsym;
using pcl_subsym::test::ScratchDir;

namespace
{
/** The problem loadCloud reports for a file ("" when it loads). */
std::string
problem (const std::string& path)
{
  try {
    loadCloud (path);
  }
  catch (const InputError& e) {
    EXPECT_EQ (e.file (), path);
    return e.problem ();
  }
  return "";
}

/** The same for loadFileRows. */
std::string
rowsProblem (const std::string& path)
{
  try {
    loadFileRows (path);
  }
  catch (const InputError& e) {
    return e.problem ();
  }
  return "";
}

void
write (const std::string& path, const std::string& bytes)
{
  std::ofstream (path, std::ios::binary) << bytes;
}

/** A wavy sheet of n × n points on a jittered grid (a surface that loads). */
std::vector<Eigen::Vector3f>
sheet (int n, unsigned seed = 3)
{
  std::mt19937 rng (seed);
  std::uniform_real_distribution<float> jitter (-0.3f, 0.3f);
  std::vector<Eigen::Vector3f> out;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const float x = (i + jitter (rng)) / n, y = (j + jitter (rng)) / n;
      out.emplace_back (x, y, 0.1f * std::sin (3 * x) * std::cos (2 * y));
    }
  return out;
}

std::string
asciiPcd (const std::vector<Eigen::Vector3f>& pts, std::size_t announced, const std::string& comments = "")
{
  std::ostringstream s;
  s << comments << "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH " << announced
    << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << announced << "\nDATA ascii\n";
  for (const auto& p : pts)
    s << p.x () << " " << p.y () << " " << p.z () << "\n";
  return s.str ();
}

std::string
binaryPcdHeader (const std::string& points, const std::string& count = "1 1 1")
{
  return "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT " + count + "\nWIDTH " + points +
         "\nHEIGHT 1\nPOINTS " + points + "\nDATA binary\n";
}

std::string
floats (const std::vector<Eigen::Vector3f>& pts, bool big_endian = false)
{
  std::string out (pts.size () * 12, '\0');
  for (std::size_t i = 0; i < pts.size (); ++i)
    for (int d = 0; d < 3; ++d) {
      std::uint32_t u;
      std::memcpy (&u, &pts[i][d], 4);
      if (big_endian)
        u = __builtin_bswap32 (u);
      std::memcpy (&out[i * 12 + d * 4], &u, 4);
    }
  return out;
}

std::string
plyHeader (const std::string& format, const std::string& vertices, const std::string& extra = "")
{
  return "ply\nformat " + format + " 1.0\nelement vertex " + vertices +
         "\nproperty float x\nproperty float y\nproperty float z\n" + extra + "end_header\n";
}

bool
contains (const std::string& s, const std::string& what)
{
  return s.find (what) != std::string::npos;
}
} // namespace

TEST (HostileInput, PcdSizesBeyondTheFileAreErrorsNotAllocations)
{
  ScratchDir dir ("hostile");
  const auto pts = sheet (30);
  // A count beyond 2^64 (std::stoull would throw its own exception).
  write (dir.file ("p1e23.pcd"), binaryPcdHeader ("99999999999999999999999") + floats (pts));
  EXPECT_TRUE (contains (problem (dir.file ("p1e23.pcd")), "too large")) << problem (dir.file ("p1e23.pcd"));
  // POINTS × 12 wraps modulo 2^64 to a small number.
  write (dir.file ("wrap.pcd"), binaryPcdHeader ("1537228672809129302") + floats (pts));
  EXPECT_FALSE (problem (dir.file ("wrap.pcd")).empty ());
  // COUNT 2^62 + 1 for x: the point size wraps.
  write (dir.file ("count.pcd"), binaryPcdHeader ("900", "4611686018427387905 1 1") + floats (pts));
  EXPECT_TRUE (contains (problem (dir.file ("count.pcd")), "overflows")) << problem (dir.file ("count.pcd"));
  // COUNT 10^9: no overflow, but far beyond the body.
  write (dir.file ("count9.pcd"), binaryPcdHeader ("900", "1000000000 1 1") + floats (pts));
  EXPECT_TRUE (contains (problem (dir.file ("count9.pcd")), "truncated")) << problem (dir.file ("count9.pcd"));
  // POINTS 2^40 with a small body.
  write (dir.file ("p2e40.pcd"), binaryPcdHeader ("1099511627776") + floats (pts));
  EXPECT_TRUE (contains (problem (dir.file ("p2e40.pcd")), "truncated"));
  // WIDTH × HEIGHT overflows.
  write (dir.file ("grid.pcd"), "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 4294967296\nHEIGHT 4294967296\n"
                                "DATA binary\n" +
                                    floats (pts));
  EXPECT_TRUE (contains (problem (dir.file ("grid.pcd")), "overflows")) << problem (dir.file ("grid.pcd"));
  // A NUL byte in the header.
  write (dir.file ("nul.pcd"), std::string ("VERSION .7\nFIE\0LDS x y z\n", 25) + "SIZE 4 4 4\n");
  EXPECT_TRUE (contains (problem (dir.file ("nul.pcd")), "NUL")) << problem (dir.file ("nul.pcd"));
  // The same checks guard loadFileRows (the tools that copy fields read through it).
  EXPECT_TRUE (contains (rowsProblem (dir.file ("p1e23.pcd")), "too large"));
  EXPECT_TRUE (contains (rowsProblem (dir.file ("count.pcd")), "overflows"));
}

TEST (HostileInput, PcdAsciiRowsAreCheckedAndCommentsAreLegal)
{
  ScratchDir dir ("hostile");
  const auto pts = sheet (30);
  // 250 comment lines before the header are legal.
  std::string comments;
  for (int i = 0; i < 250; ++i)
    comments += "# comment " + std::to_string (i) + "\n";
  write (dir.file ("comments.pcd"), asciiPcd (pts, pts.size (), comments));
  EXPECT_EQ (problem (dir.file ("comments.pcd")), "");

  std::string text = asciiPcd (pts, pts.size ());
  const std::size_t data = text.find ("DATA ascii\n") + 11;
  const auto withRow = [&] (int row, const std::string& replacement) {
    std::size_t b = data;
    for (int r = 0; r < row; ++r)
      b = text.find ('\n', b) + 1;
    const std::size_t e = text.find ('\n', b);
    return text.substr (0, b) + replacement + text.substr (e);
  };
  // Header lines: 10, so row 500 of the body is line 510.
  write (dir.file ("words.pcd"), withRow (499, "abc def ghi"));
  EXPECT_EQ (problem (dir.file ("words.pcd")), "line 510: 'abc' is not a number");
  write (dir.file ("short.pcd"), withRow (9, "1.0 2.0"));
  EXPECT_EQ (problem (dir.file ("short.pcd")), "line 20: 2 values, the header's fields take 3");
  // More rows than POINTS.
  write (dir.file ("extra.pcd"), asciiPcd (pts, 500));
  EXPECT_EQ (problem (dir.file ("extra.pcd")), "line 511: more rows than the header's POINTS 500");
  // Fewer rows than POINTS.
  write (dir.file ("fewer.pcd"), asciiPcd (pts, 1000));
  EXPECT_TRUE (contains (problem (dir.file ("fewer.pcd")), "truncated")) << problem (dir.file ("fewer.pcd"));
  EXPECT_EQ (rowsProblem (dir.file ("words.pcd")), "line 510: 'abc' is not a number");
}

TEST (HostileInput, PlyCountsThatWrapOrExceedTheBodyAreTruncatedErrors)
{
  ScratchDir dir ("hostile");
  const auto pts = sheet (30);
  const std::string body = floats (pts);
  // 2^62 vertices × 12 bytes wraps to 0 (PCL's PLYReader asserted on it).
  write (dir.file ("v2e62.ply"), plyHeader ("binary_little_endian", "4611686018427387904") + body);
  EXPECT_TRUE (contains (problem (dir.file ("v2e62.ply")), "truncated")) << problem (dir.file ("v2e62.ply"));
  write (dir.file ("v2e62be.ply"), plyHeader ("binary_big_endian", "4611686018427387904") + floats (pts, true));
  EXPECT_TRUE (contains (problem (dir.file ("v2e62be.ply")), "truncated"));
  // 2^61 vertices of 4 doubles (× 32 wraps to 0).
  write (dir.file ("d2e61.ply"), "ply\nformat binary_little_endian 1.0\nelement vertex 2305843009213693952\n"
                                 "property double x\nproperty double y\nproperty double z\nproperty double w\n"
                                 "end_header\n" +
                                     body);
  EXPECT_TRUE (contains (problem (dir.file ("d2e61.ply")), "truncated"));
  // A list property in the vertex with 2^40 vertices.
  write (dir.file ("list.ply"),
         plyHeader ("binary_little_endian", "1099511627776", "property list uchar int extra\n") + body);
  EXPECT_TRUE (contains (problem (dir.file ("list.ply")), "truncated"));
  // 2^40 faces after the right number of vertices.
  write (dir.file ("f2e40.ply"), plyHeader ("binary_little_endian", std::to_string (pts.size ()),
                                            "element face 1099511627776\nproperty list uchar int vertex_indices\n") +
                                     body);
  EXPECT_TRUE (contains (problem (dir.file ("f2e40.ply")), "face")) << problem (dir.file ("f2e40.ply"));
  // Fewer vertices declared than stored.
  write (dir.file ("fewer.ply"), plyHeader ("binary_little_endian", "450") + body);
  EXPECT_TRUE (contains (problem (dir.file ("fewer.ply")), "bytes more than")) << problem (dir.file ("fewer.ply"));
  // A count beyond 2^63.
  write (dir.file ("huge.ply"), plyHeader ("binary_little_endian", "99999999999999999999999") + body);
  EXPECT_TRUE (contains (problem (dir.file ("huge.ply")), "too large"));
  EXPECT_TRUE (contains (rowsProblem (dir.file ("v2e62.ply")), "truncated"));
}

// A control byte in place of a header line's newline: to us one odd property name, to
// PCL's parser another layout, whose vertex list it then sized wrongly and asserted on
// (a libFuzzer finding: the process aborted). The header is text; such a byte is an error.
TEST (HostileInput, PlyHeaderWithAControlCharacterIsAnError)
{
  ScratchDir dir ("hostile");
  std::string body (4 * 3 + 4 + 64 * 4, '\0');
  body[12] = 64; // the list holds 64 floats
  write (dir.file ("ctrl.ply"), "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\n"
                                "property float y\x06property int32 z\nproperty list uint float extra\n"
                                "end_header\n" +
                                    body);
  EXPECT_TRUE (contains (problem (dir.file ("ctrl.ply")), "control character 0x06 on header line 5"))
      << problem (dir.file ("ctrl.ply"));
  // A tab is white space, as in any text header.
  write (dir.file ("tab.ply"), "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty\tfloat y\n"
                               "property float z\nend_header\n0 0 0\n");
  EXPECT_FALSE (contains (problem (dir.file ("tab.ply")), "control character")) << problem (dir.file ("tab.ply"));
}

TEST (HostileInput, PlyAsciiRowsAreCounted)
{
  ScratchDir dir ("hostile");
  const auto pts = sheet (30);
  std::ostringstream rows;
  for (const auto& p : pts)
    rows << p.x () << " " << p.y () << " " << p.z () << "\n";
  write (dir.file ("ok.ply"), plyHeader ("ascii", std::to_string (pts.size ())) + rows.str ());
  EXPECT_EQ (problem (dir.file ("ok.ply")), "");
  // 7 header lines: vertex row 1 is line 8.
  write (dir.file ("fewer.ply"), plyHeader ("ascii", "450") + rows.str ());
  EXPECT_EQ (problem (dir.file ("fewer.ply")),
             "line 458: more rows than the header's elements announce (450 vertices)");
  write (dir.file ("more.ply"), plyHeader ("ascii", "1000") + rows.str ());
  EXPECT_TRUE (contains (problem (dir.file ("more.ply")), "truncated"));
  std::string text = rows.str ();
  std::size_t b = 0;
  for (int r = 0; r < 99; ++r)
    b = text.find ('\n', b) + 1;
  text = text.substr (0, b) + "x y z" + text.substr (text.find ('\n', b));
  write (dir.file ("words.ply"), plyHeader ("ascii", std::to_string (pts.size ())) + text);
  EXPECT_EQ (problem (dir.file ("words.ply")), "line 107: 'x' is not a number");
}

TEST (HostileInput, ObjIsReadByOurOwnCheckedReader)
{
  ScratchDir dir ("hostile");
  const auto pts = sheet (20);
  std::ostringstream v;
  for (const auto& p : pts)
    v << "v " << p.x () << " " << p.y () << " " << p.z () << "\n";
  // A valid mesh: absolute, relative and v//vn corners; a vn per vertex in order.
  std::ostringstream ok;
  ok << "# a sheet\no sheet\n" << v.str ();
  for (std::size_t i = 0; i < pts.size (); ++i)
    ok << "vn 0 0 1\n";
  ok << "f 1 2 22\nf -1 -2 -3\nf 3/1 4/2 23/3\n";
  write (dir.file ("ok.obj"), ok.str ());
  const LoadedCloud in = loadCloud (dir.file ("ok.obj"));
  EXPECT_EQ (in.cloud->size (), pts.size ());
  EXPECT_EQ (in.polygons.size (), 3u);
  EXPECT_TRUE (in.normals_from_file);
  // The faces name the same positions as in the file, through the canonical order.
  const auto& f = in.polygons[0].vertices;
  EXPECT_EQ (in.input_index[f[0]], 0u);
  EXPECT_EQ (in.input_index[f[1]], 1u);
  EXPECT_EQ (in.input_index[f[2]], 21u);
  EXPECT_EQ (in.input_index[in.polygons[1].vertices[0]], pts.size () - 1);

  write (dir.file ("abc.obj"), v.str () + "f a b c\n");
  EXPECT_EQ (problem (dir.file ("abc.obj")), "line 401: 'a' is not a face corner (v, v/vt, v//vn)");
  write (dir.file ("e20.obj"), v.str () + "f 1 2 99999999999999999999\n");
  EXPECT_TRUE (contains (problem (dir.file ("e20.obj")), "line 401: '99999999999999999999'"));
  write (dir.file ("beyond.obj"), v.str () + "f 1 2 999999\n");
  EXPECT_EQ (problem (dir.file ("beyond.obj")), "a face refers to vertex 999999 beyond the 400 vertices");
  write (dir.file ("rel.obj"), v.str () + "f -1 -2 -999999\n");
  EXPECT_EQ (problem (dir.file ("rel.obj")), "line 401: vertex index -999999 is out of range");
  write (dir.file ("two.obj"), "v 1 2\n" + v.str ());
  EXPECT_EQ (problem (dir.file ("two.obj")), "line 1: a 'v' line needs 3 coordinates, found 2");
  write (dir.file ("vn.obj"), v.str () + "vn 0 0 1\nf 1//5 2//1 3//1\n");
  EXPECT_TRUE (contains (problem (dir.file ("vn.obj")), "normal index 5 is out of range"));
  write (dir.file ("zero.obj"), v.str () + "f 0 1 2\n");
  EXPECT_FALSE (problem (dir.file ("zero.obj")).empty ());
  write (dir.file ("corners.obj"), v.str () + "f 1 2\n");
  EXPECT_EQ (problem (dir.file ("corners.obj")), "line 401: a face needs at least 3 corners");
  EXPECT_EQ (rowsProblem (dir.file ("abc.obj")), "line 401: 'a' is not a face corner (v, v/vt, v//vn)");
}

TEST (HostileInput, XyzEmptyFieldsAndCoordinatesBeyondFloat)
{
  ScratchDir dir ("hostile");
  const auto pts = sheet (30);
  const auto rows = [&] (const std::string& sep, const std::string& tail = "") {
    std::ostringstream s;
    s.precision (9);
    for (const auto& p : pts)
      s << p.x () << sep << p.y () << sep << p.z () << tail << "\n";
    return s.str ();
  };
  write (dir.file ("ok.csv.xyz"), rows (", ", ","));
  EXPECT_EQ (problem (dir.file ("ok.csv.xyz")), ""); // one trailing separator is allowed
  write (dir.file ("empty.xyz"), rows (",") + "1,,2,3\n");
  EXPECT_EQ (problem (dir.file ("empty.xyz")), "line 901: an empty field (two separators in a row)");
  write (dir.file ("lead.xyz"), ";1;2;3\n" + rows (";"));
  EXPECT_EQ (problem (dir.file ("lead.xyz")), "line 1: an empty field (two separators in a row)");
  // 1e300 + small: finite in double, inf when written back in float.
  write (dir.file ("e300.xyz"), rows (" ") + "1e300 1 1\n");
  EXPECT_TRUE (contains (problem (dir.file ("e300.xyz")), "point 901 has a coordinate of"))
      << problem (dir.file ("e300.xyz"));
  EXPECT_TRUE (contains (rowsProblem (dir.file ("e300.xyz")), "beyond single precision"));
  // An extent that overflows float's squares (a cloud scaled by 1e30 found nothing).
  std::ostringstream big;
  for (const auto& p : pts)
    big << p.x () * 1.5e38 << " " << p.y () * -1.5e38 << " " << p.z () << "\n";
  write (dir.file ("wide.xyz"), big.str ());
  EXPECT_TRUE (contains (problem (dir.file ("wide.xyz")), "rescale the coordinates"))
      << problem (dir.file ("wide.xyz"));
  std::ostringstream scaled;
  for (const auto& p : pts)
    scaled << p.x () * 1e30 << " " << p.y () * 1e30 << " " << p.z () * 1e30 << "\n";
  write (dir.file ("scaled.xyz"), scaled.str ());
  EXPECT_TRUE (contains (problem (dir.file ("scaled.xyz")), "rescale the coordinates"));
  // Text rows keep double coordinates through loadFileRows.
  write (dir.file ("geo.xyz"), "500000.125 4500000.25 12.5\n" + rows (" "));
  const pcl::PCLPointCloud2 blob = loadFileRows (dir.file ("geo.xyz"));
  ASSERT_NE (blobField (blob, "x"), nullptr);
  EXPECT_EQ (blobField (blob, "x")->datatype, pcl::PCLPointField::FLOAT64);
  EXPECT_EQ (blobFieldValue (blob, *blobField (blob, "y"), 0), 4500000.25);
}

TEST (HostileInput, NonRegularFilesAreRefusedWithoutOpening)
{
  ScratchDir dir ("hostile");
  // A FIFO without a writer: opening it would block forever.
  ASSERT_EQ (::mkfifo (dir.file ("fifo.pcd").c_str (), 0600), 0);
  EXPECT_EQ (problem (dir.file ("fifo.pcd")), "not a regular file (a FIFO)");
  EXPECT_EQ (rowsProblem (dir.file ("fifo.pcd")), "not a regular file (a FIFO)");
  EXPECT_EQ (problem ("/dev/zero"), "not a regular file (a character device)");
  std::filesystem::create_symlink ("/dev/urandom", dir.file ("random.xyz"));
  EXPECT_EQ (problem (dir.file ("random.xyz")), "not a regular file (a character device)");
  std::filesystem::create_symlink (dir.file ("nowhere.pcd"), dir.file ("dangling.pcd"));
  EXPECT_EQ (problem (dir.file ("dangling.pcd")), "a dangling or looping symbolic link");
  try {
    loadCloud ("");
    ADD_FAILURE () << "an empty file name loaded";
  }
  catch (const InputError& e) {
    EXPECT_EQ (e.problem (), "an empty file name");
  }
}

TEST (HostileInput, FarOutliersDoNotMakeASurfaceALine)
{
  ScratchDir dir ("hostile");
  auto pts = sheet (40);
  pts.emplace_back (1e9f, 1e9f, 0.0f);
  write (dir.file ("outlier.pcd"), asciiPcd (pts, pts.size ()));
  EXPECT_EQ (problem (dir.file ("outlier.pcd")), "");
  // But a line with one point off it is still (nearly) a line.
  std::vector<Eigen::Vector3f> line;
  for (int i = 0; i < 5000; ++i)
    line.emplace_back (0.001f * i, 0.002f * i, 0.0f);
  line.emplace_back (0.0f, 1000.0f, 100.0f);
  write (dir.file ("line.pcd"), asciiPcd (line, line.size ()));
  EXPECT_EQ (problem (dir.file ("line.pcd")), "nearly all points lie on one line (no surface to analyse)");
}

TEST (HostileInput, APermutedFileGivesTheSameAnalysisCloud)
{
  ScratchDir dir ("hostile");
  const auto pts = sheet (40);
  std::vector<std::size_t> perm (pts.size ());
  std::iota (perm.begin (), perm.end (), std::size_t (0));
  std::shuffle (perm.begin (), perm.end (), std::mt19937 (7));
  std::vector<Eigen::Vector3f> shuffled;
  for (const std::size_t i : perm)
    shuffled.push_back (pts[i]);
  write (dir.file ("a.pcd"), asciiPcd (pts, pts.size ()));
  write (dir.file ("b.pcd"), asciiPcd (shuffled, shuffled.size ()));
  const LoadedCloud a = loadCloud (dir.file ("a.pcd")), b = loadCloud (dir.file ("b.pcd"));
  ASSERT_EQ (a.cloud->size (), b.cloud->size ());
  for (std::size_t i = 0; i < a.cloud->size (); ++i) {
    ASSERT_EQ ((*a.cloud)[i].getVector3fMap (), (*b.cloud)[i].getVector3fMap ()) << i;
    ASSERT_EQ ((*a.cloud)[i].getNormalVector3fMap (), (*b.cloud)[i].getNormalVector3fMap ()) << i;
    // Row r of b is row perm[r] of a.
    ASSERT_EQ (perm[b.input_index[i]], a.input_index[i]);
  }
}

TEST (HostileInput, SurfaceVariationTellsAVolumeFromASurface)
{
  // A plane, a noisy sphere and points filling a cube.
  pcl::PointCloud<pcl::PointNormal> plane, sphere, cube;
  std::mt19937 rng (5);
  std::uniform_real_distribution<float> u (0.0f, 1.0f);
  std::normal_distribution<float> noise (0.0f, 0.005f);
  for (int i = 0; i < 20000; ++i) {
    pcl::PointNormal p;
    p.x = u (rng);
    p.y = u (rng);
    p.z = 0.0f;
    plane.push_back (p);
    const float z = 2.0f * u (rng) - 1.0f, phi = 2.0f * static_cast<float> (M_PI) * u (rng), r = std::sqrt (1 - z * z);
    p.x = r * std::cos (phi) + noise (rng);
    p.y = r * std::sin (phi) + noise (rng);
    p.z = z + noise (rng);
    sphere.push_back (p);
    p.x = u (rng);
    p.y = u (rng);
    p.z = u (rng);
    cube.push_back (p);
  }
  EXPECT_LT (medianSurfaceVariation (plane), 1e-6);
  EXPECT_LT (medianSurfaceVariation (sphere), 0.1);
  EXPECT_GT (medianSurfaceVariation (cube), 0.24);
}

TEST (HostileInput, PlyVertexListsOfDifferentLengthsAreRefused)
{
  // PCL's PLYReader sizes a vertex list by the first vertex and aborts on a longer one
  // (found by the fuzzer: 3 vertices, lists of 0, 0 and 1 items).
  ScratchDir dir ("hostile");
  const auto pts = sheet (30);
  const auto body = [&] (std::uint32_t last_count) {
    std::string out;
    for (std::size_t i = 0; i < pts.size (); ++i) {
      out += floats ({pts[i]});
      const std::uint32_t n = i + 1 == pts.size () ? last_count : 1;
      out.append (reinterpret_cast<const char*> (&n), 4);
      for (std::uint32_t k = 0; k < n; ++k) {
        const float f = 0.5f;
        out.append (reinterpret_cast<const char*> (&f), 4);
      }
    }
    return out;
  };
  const std::string header =
      plyHeader ("binary_little_endian", std::to_string (pts.size ()), "property list uint float extra\n");
  write (dir.file ("same.ply"), header + body (1));
  EXPECT_EQ (problem (dir.file ("same.ply")), "");
  write (dir.file ("grows.ply"), header + body (2));
  EXPECT_EQ (
      problem (dir.file ("grows.ply")),
      "vertex 899 has a list of 2 items where the first vertex has 1 (lists in vertices must all have one length)");
  write (dir.file ("huge.ply"), header + body (1).substr (0, 100) + std::string ("\xf0\xff\xff\xff", 4));
  EXPECT_FALSE (problem (dir.file ("huge.ply")).empty ());
}

TEST (HostileInput, HeaderKeywordsTwiceAreRefused)
{
  // Found by the fuzzer: a second COUNT line was read one way here and another by PCL,
  // whose reader then looped for minutes over a point of 9 GB.
  ScratchDir dir ("hostile");
  const auto pts = sheet (30);
  write (dir.file ("count2.pcd"),
         "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nCOUNT 1 1 4611686010\n"
         "WIDTH 900\nHEIGHT 1\nPOINTS 900\nDATA binary\n" +
             floats (pts));
  EXPECT_EQ (problem (dir.file ("count2.pcd")), "not a valid PCD file (a second COUNT line, line 6)");
  write (dir.file ("view.pcd"), "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 900\nHEIGHT 1\n"
                                "VIEWPOINT 0 0 0 1 0 0  CE F F [\nPOINTS 900\nDATA binary\n" +
                                    floats (pts));
  EXPECT_EQ (problem (dir.file ("view.pcd")), "not a valid PCD file (VIEWPOINT needs 7 finite numbers, line 8)");
  write (dir.file ("big.pcd"), "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 2000000000\nWIDTH 1\nPOINTS 1\n"
                               "DATA binary\n" +
                                   floats (pts));
  EXPECT_TRUE (contains (problem (dir.file ("big.pcd")), "a point of 8000000008 bytes"))
      << problem (dir.file ("big.pcd"));
  write (dir.file ("two.ply"), "ply\nformat binary_little_endian 1.0\nelement vertex 900\nproperty float x\n"
                               "property float y\nproperty float z\nelement vertex 10\nproperty float x\nend_header\n" +
                                   floats (pts));
  EXPECT_EQ (problem (dir.file ("two.ply")), "not a valid PLY file (a second element 'vertex', line 7)");
}

TEST (HostileInput, OurPcdReaderReadsWhatPclWritesInEveryEncoding)
{
  // Our own reader replaced pcl::PCDReader (which read freed memory when a binary body
  // began with the word COLUMNS): the three encodings PCL writes read back the same.
  ScratchDir dir ("hostile");
  pcl::PointCloud<pcl::PointXYZRGBNormal> cloud;
  std::mt19937 rng (2);
  std::uniform_real_distribution<float> u (-1.0f, 1.0f);
  for (int i = 0; i < 500; ++i) {
    pcl::PointXYZRGBNormal p;
    p.x = u (rng);
    p.y = u (rng);
    p.z = 0.1f * u (rng);
    p.r = static_cast<std::uint8_t> (i % 256);
    p.g = 7;
    p.b = 200;
    p.normal_x = 0.0f;
    p.normal_y = 0.0f;
    p.normal_z = 1.0f;
    p.curvature = 0.25f * u (rng);
    cloud.push_back (p);
  }
  pcl::io::savePCDFileBinary (dir.file ("b.pcd"), cloud);
  pcl::io::savePCDFileBinaryCompressed (dir.file ("c.pcd"), cloud);
  pcl::io::savePCDFileASCII (dir.file ("a.pcd"), cloud);
  for (const char* name : {"b.pcd", "c.pcd", "a.pcd"}) {
    SCOPED_TRACE (name);
    const pcl::PCLPointCloud2 blob = loadFileRows (dir.file (name));
    ASSERT_EQ (blob.width, 500u);
    for (const char* field : {"x", "y", "z", "rgb", "normal_z", "curvature"})
      ASSERT_NE (blobField (blob, field), nullptr) << field;
    for (std::size_t i = 0; i < 500; ++i) {
      ASSERT_NEAR (blobFieldValue (blob, *blobField (blob, "x"), i), cloud[i].x, 1e-6);
      ASSERT_NEAR (blobFieldValue (blob, *blobField (blob, "curvature"), i), cloud[i].curvature, 1e-6);
      ASSERT_EQ (blobFieldValue (blob, *blobField (blob, "normal_z"), i), 1.0);
      std::uint32_t rgb = 0;
      const auto* f = blobField (blob, "rgb");
      std::memcpy (&rgb, blob.data.data () + i * blob.point_step + f->offset, 4);
      ASSERT_EQ ((rgb >> 16) & 0xff, static_cast<std::uint32_t> (i % 256));
    }
  }
  // A binary body that starts with a header keyword is data like any other.
  std::string text = binaryPcdHeader ("900");
  std::string body = floats (sheet (30));
  body.replace (0, 8, "COLUMNS ");
  write (dir.file ("columns.pcd"), text + body);
  const std::string p = problem (dir.file ("columns.pcd"));
  EXPECT_TRUE (p.empty () || p.find ("rescale") != std::string::npos) << p;
  // A corrupt LZF stream is an error, not a crash.
  std::string compressed = test::readAll (dir.file ("c.pcd"));
  const std::size_t data = compressed.find ("DATA binary_compressed\n") + 23;
  for (std::size_t k = data + 8; k < compressed.size (); k += 13)
    compressed[k] = static_cast<char> (compressed[k] ^ 0x5a);
  write (dir.file ("bad_lzf.pcd"), compressed);
  EXPECT_TRUE (contains (problem (dir.file ("bad_lzf.pcd")), "corrupt compressed PCD data"))
      << problem (dir.file ("bad_lzf.pcd"));
}
