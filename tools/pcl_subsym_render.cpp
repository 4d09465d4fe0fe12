/*
 * pcl_subsym_render INPUT -o OUT.png [--color-by FIELD] [--graph graph.json] [--view V]
 *                   [--size WxH] [--point-size PX]
 *
 * Headless pictures of clouds and feature graphs: a small software splat renderer
 * (z-buffered, orthographic) written to PNG with VTK's vtkPNGWriter. No display, no X
 * server, no OpenGL: pcl::visualization needs a window, CI machines have none.
 */
#include "palette.h"
#include "tool_common.h"

#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/io/input_error.h>
#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/order_statistics.h>

#include <pcl/PCLPointCloud2.h>
#include <pcl/common/io.h>

#include <vtkImageData.h>
#include <vtkLogger.h>
#include <vtkNew.h>
#include <vtkPNGWriter.h>
#include <vtkUnsignedCharArray.h>

#include <Eigen/Geometry>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <map>

using namespace pcl_subsym;

namespace
{

using Rgb = std::array<unsigned char, 3>;

/** Bounds of --size and --point-size: the work is about points x (2 r + 1)^2 pixels and
  * the canvas 7 bytes a pixel. */
constexpr int kMinSize = 16, kMaxSize = 8192;
constexpr int kMaxPointSize = 64;

/** The labels' palette (labels.ply's colours). */
Rgb
categorical (long id)
{
  const auto c = tools::labelColour (id);
  return {c[0], c[1], c[2]};
}

/** Diverging map for signed values in [-1, 1]: blue (negative), white, yellow (positive),
  * the paper's Figure 1b colours. */
Rgb
diverging (double t)
{
  t = std::max (-1.0, std::min (1.0, t));
  const Rgb white{235, 235, 235}, neg{40, 80, 220}, pos{240, 200, 20};
  const Rgb& end = t < 0 ? neg : pos;
  const double a = std::abs (t);
  Rgb c;
  for (int k = 0; k < 3; ++k)
    c[k] = static_cast<unsigned char> ((1 - a) * white[k] + a * end[k]);
  return c;
}

struct Scene
{
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Vector3f> normals; // empty when the file has none
  std::vector<Rgb> colours;
};

float
fieldValue (const pcl::PCLPointCloud2& blob, const pcl::PCLPointField& f, std::size_t i)
{
  return static_cast<float> (blobFieldValue (blob, f, i));
}

Scene
loadScene (const std::string& path, const std::string& colour_by)
{
  // The checked readers of loadCloud: PCL's own trust the header (a damaged file crashes
  // them or makes them allocate what the header claims).
  tools::checkInputFile (path);
  const pcl::PCLPointCloud2 blob = loadFileRows (path);
  const auto *fx = blobField (blob, "x"), *fy = blobField (blob, "y"), *fz = blobField (blob, "z");
  if (!fx || !fy || !fz)
    throw InputError (path, "the file has no x, y, z point fields");
  const auto *nx = blobField (blob, "normal_x"), *ny = blobField (blob, "normal_y"), *nz = blobField (blob, "normal_z");

  const pcl::PCLPointField* cf = nullptr;
  std::string mode = colour_by;
  if (mode == "auto") {
    for (const char* name : {"label", "instance", "kind", "kmax", "rgb", "rgba"})
      if (blobField (blob, name)) {
        mode = name;
        break;
      }
    if (mode == "auto")
      mode = "shade";
  }
  const pcl::PCLPointField *fu = nullptr, *fv = nullptr, *fw = nullptr, *fg = nullptr;
  if (mode == "texture") {
    fu = blobField (blob, "u");
    fv = blobField (blob, "v");
    fw = blobField (blob, "w");
    fg = blobField (blob, "group");
    if (!fu || !fv || !fw || !fg)
      throw tools::UsageError ("--color-by texture: " + path + " has no u v w and group fields (a labels.pcd)");
  }
  else if (mode != "shade" && mode != "height") {
    cf = blobField (blob, mode);
    if (!cf)
      throw tools::UsageError ("--color-by " + mode + ": " + path + " has no field '" + mode + "'");
  }

  const std::size_t n = static_cast<std::size_t> (blob.width) * blob.height;
  Scene s;
  std::vector<float> values;
  std::vector<Eigen::Vector3f> uvw;
  std::vector<int> groups;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f p (fieldValue (blob, *fx, i), fieldValue (blob, *fy, i), fieldValue (blob, *fz, i));
    if (!p.allFinite ())
      continue;
    s.points.push_back (p);
    if (fu) {
      uvw.emplace_back (fieldValue (blob, *fu, i), fieldValue (blob, *fv, i), fieldValue (blob, *fw, i));
      groups.push_back (static_cast<int> (fieldValue (blob, *fg, i)));
    }
    if (nx && ny && nz)
      s.normals.emplace_back (fieldValue (blob, *nx, i), fieldValue (blob, *ny, i), fieldValue (blob, *nz, i));
    values.push_back (cf ? fieldValue (blob, *cf, i) : 0.0f);
    if (cf && (mode == "rgb" || mode == "rgba") && pcl::getFieldSize (cf->datatype) == 4) {
      std::uint32_t packed;
      std::memcpy (&packed, blob.data.data () + i * blob.point_step + cf->offset, 4);
      s.colours.push_back ({static_cast<unsigned char> ((packed >> 16) & 255),
                            static_cast<unsigned char> ((packed >> 8) & 255),
                            static_cast<unsigned char> (packed & 255)});
    }
  }
  if (s.points.empty ())
    throw InputError (path, "no finite points to render");
  if (!s.colours.empty ())
    return s;

  if (mode == "shade" || mode == "height") {
    s.colours.assign (s.points.size (), {200, 200, 200});
    return s;
  }
  if (mode == "texture") {
    // The paper's Figure 5 view: a texture painted on each group's reference instance
    // (a checkerboard of 8 cells along the largest extent of its u v w, in the plane of
    // its two largest extents, one colour per cell) and carried to every instance through
    // u v w, so corresponding points have the same colour.
    std::map<int, Eigen::AlignedBox3f> boxes;
    for (std::size_t i = 0; i < uvw.size (); ++i)
      if (groups[i] >= 0 && uvw[i].allFinite ())
        boxes[groups[i]].extend (uvw[i]);
    for (std::size_t i = 0; i < uvw.size (); ++i) {
      if (groups[i] < 0 || !uvw[i].allFinite ()) {
        s.colours.push_back ({200, 200, 200});
        continue;
      }
      const Eigen::AlignedBox3f& box = boxes[groups[i]];
      const Eigen::Vector3f extent = box.sizes ();
      int a = 0, b = 1;
      for (int k = 0; k < 3; ++k)
        if (extent[k] > extent[a])
          a = k;
      b = a == 0 ? 1 : 0;
      for (int k = 0; k < 3; ++k)
        if (k != a && extent[k] > extent[b])
          b = k;
      const float cell = std::max (extent[a] / 8.0f, 1e-30f);
      const Eigen::Vector3f r = uvw[i] - box.min ();
      const long ix = static_cast<long> (std::floor (r[a] / cell)), iy = static_cast<long> (std::floor (r[b] / cell));
      const Rgb c = categorical (1 + ((ix * 7 + iy * 3) % 13 + 13) % 13);
      const bool dark = ((ix + iy) % 2 + 2) % 2 == 1;
      s.colours.push_back (dark ? Rgb{static_cast<unsigned char> (c[0] / 2), static_cast<unsigned char> (c[1] / 2),
                                      static_cast<unsigned char> (c[2] / 2)}
                                : c);
    }
    return s;
  }
  if (mode == "label" || mode == "instance" || mode == "edge" || mode == "group") {
    for (const float v : values)
      s.colours.push_back (categorical (std::isfinite (v) && std::abs (v) < 1e9f
                                            ? static_cast<long> (v) + (mode == "group" || mode == "edge" ? 1 : 0)
                                            : 0));
    return s;
  }
  // Signed scalar: scale by the 95th percentile of |value|.
  std::vector<float> mags;
  for (const float v : values)
    if (std::isfinite (v))
      mags.push_back (std::abs (v));
  float scale = 1.0f;
  if (!mags.empty ()) {
    scale = std::max (nthSmallest (mags, mags.size () * 95 / 100), 1e-30f);
  }
  for (const float v : values)
    s.colours.push_back (std::isfinite (v) ? diverging (v / scale) : Rgb{255, 0, 255});
  return s;
}

/** Orthographic view: rows of the rotation map world to (right, up, toward viewer). */
Eigen::Matrix3f
viewRotation (const std::string& view)
{
  Eigen::Matrix3f r;
  if (view == "x" || view == "+x") // look along -x: right = y... viewer on +x side
    r << 0, 1, 0, 0, 0, 1, 1, 0, 0;
  else if (view == "-x")
    r << 0, -1, 0, 0, 0, 1, -1, 0, 0;
  else if (view == "y" || view == "+y")
    r << -1, 0, 0, 0, 0, 1, 0, 1, 0;
  else if (view == "-y")
    r << 1, 0, 0, 0, 0, 1, 0, -1, 0;
  else if (view == "z" || view == "+z")
    r << 1, 0, 0, 0, 1, 0, 0, 0, 1;
  else if (view == "-z")
    r << -1, 0, 0, 0, 1, 0, 0, 0, -1;
  else if (view == "iso") {
    const Eigen::Vector3f toward = Eigen::Vector3f (1, -1.2f, 1.4f).normalized ();
    const Eigen::Vector3f right = Eigen::Vector3f::UnitZ ().cross (toward).normalized ();
    const Eigen::Vector3f up = toward.cross (right);
    r.row (0) = right;
    r.row (1) = up;
    r.row (2) = toward;
  }
  else
    throw tools::UsageError ("--view " + view + ": expected x, -x, y, -y, z, -z or iso");
  return r;
}

struct Canvas
{
  int w, h;
  std::vector<unsigned char> rgb;
  std::vector<float> depth;
  Canvas (int w_, int h_)
    : w (w_)
    , h (h_)
    , rgb (static_cast<std::size_t> (w_) * h_ * 3, 255)
    , depth (static_cast<std::size_t> (w_) * h_, -std::numeric_limits<float>::infinity ())
  {}
  void
  put (int x, int y, float z, const Rgb& c, bool on_top = false)
  {
    if (x < 0 || y < 0 || x >= w || y >= h)
      return;
    const std::size_t i = static_cast<std::size_t> (y) * w + x;
    if (!on_top && z < depth[i])
      return;
    depth[i] = on_top ? std::numeric_limits<float>::infinity () : z;
    std::copy (c.begin (), c.end (), rgb.begin () + 3 * i);
  }
};

/** The canvas as PNG bytes (VTK writes to memory; the file is ours to write, checked). */
std::string
encodePng (const Canvas& c)
{
  vtkNew<vtkImageData> image;
  image->SetDimensions (c.w, c.h, 1);
  image->AllocateScalars (VTK_UNSIGNED_CHAR, 3);
  auto* dst = static_cast<unsigned char*> (image->GetScalarPointer ());
  if (!dst)
    throw std::bad_alloc (); // VTK reports a failed allocation only by a null pointer
  // VTK images start at the bottom row.
  for (int y = 0; y < c.h; ++y)
    std::copy (c.rgb.begin () + 3 * static_cast<std::size_t> (c.h - 1 - y) * c.w,
               c.rgb.begin () + 3 * static_cast<std::size_t> (c.h - y) * c.w,
               dst + 3 * static_cast<std::size_t> (y) * c.w);
  vtkNew<vtkPNGWriter> writer;
  writer->WriteToMemoryOn ();
  writer->SetInputData (image);
  writer->Write ();
  vtkUnsignedCharArray* png = writer->GetResult ();
  if (writer->GetErrorCode () != 0 || !png || png->GetNumberOfValues () == 0)
    throw std::runtime_error ("the PNG encoder failed");
  const auto* bytes = reinterpret_cast<const char*> (png->GetPointer (0));
  return std::string (bytes, bytes + png->GetNumberOfValues ());
}

/** Clip the segment a–b (canvas pixels) to the canvas grown by a pixel; false when it
  * misses it (Liang–Barsky). Keeps a far-off graph point from costing a step per pixel
  * of its distance. */
bool
clipToCanvas (Eigen::Vector3f& a, Eigen::Vector3f& b, int w, int h)
{
  if (!a.allFinite () || !b.allFinite ())
    return false;
  float t0 = 0.0f, t1 = 1.0f;
  const Eigen::Vector3f d = b - a;
  const float lo[2] = {-2.0f, -2.0f}, hi[2] = {w + 1.0f, h + 1.0f};
  for (int k = 0; k < 2; ++k) {
    if (d[k] == 0.0f) {
      if (a[k] < lo[k] || a[k] > hi[k])
        return false;
      continue;
    }
    float ta = (lo[k] - a[k]) / d[k], tb = (hi[k] - a[k]) / d[k];
    if (ta > tb)
      std::swap (ta, tb);
    t0 = std::max (t0, ta);
    t1 = std::min (t1, tb);
    if (t0 > t1)
      return false;
  }
  const Eigen::Vector3f a0 = a;
  a = a0 + t0 * d;
  b = a0 + t1 * d;
  return true;
}

/** Image size of --size WxH: two integers of [16, 8192] (a 8192x8192 canvas takes about
  * 470 MB). */
void
parseSize (const std::string& text, int& w, int& h)
{
  const auto x = text.find ('x');
  const auto digits = [] (const std::string& t) {
    return !t.empty () && t.size () <= 5 &&
           std::all_of (t.begin (), t.end (), [] (unsigned char c) { return std::isdigit (c); });
  };
  if (x == std::string::npos || !digits (text.substr (0, x)) || !digits (text.substr (x + 1)))
    throw tools::UsageError ("--size " + text + ": expected WxH (pixels)");
  w = std::stoi (text.substr (0, x));
  h = std::stoi (text.substr (x + 1));
  if (w < kMinSize || h < kMinSize || w > kMaxSize || h > kMaxSize)
    throw tools::UsageError ("--size " + text + ": width and height must be in [" + std::to_string (kMinSize) + ", " +
                             std::to_string (kMaxSize) + "]");
}

} // namespace

int
main (int argc, char** argv)
{
  // VTK's own messages (e.g. on a failed allocation) would add lines to the one-line
  // `error: …` of the tool contract; failures come back as return values instead.
  vtkObject::GlobalWarningDisplayOff ();
  vtkLogger::SetStderrVerbosity (vtkLogger::VERBOSITY_OFF);
  return tools::runTool ([&] {
    tools::ArgParser args ("pcl_subsym_render", "INPUT -o OUT.png [options]",
                           "Render a point cloud (PCD or PLY) to a PNG, headless: orthographic, z-buffered splats,\n"
                           "coloured by a field, optionally with a feature graph (graph.json) drawn on top.\n"
                           "Colour modes: label/instance/group/edge (categorical), kind/kmax/any scalar (blue\n"
                           "negative, yellow positive), rgb, shade (grey with normal shading), texture (a labels.pcd:\n"
                           "a checkerboard painted on each group's reference instance and carried to the other\n"
                           "instances through u v w, so corresponding points share a colour).");
    args.addOption ("-o,--output", "OUT.png", "the picture to write");
    args.addOption ("--color-by", "FIELD", "field that colours the points",
                    "auto: label, instance, kind, kmax, rgb, else shade");
    args.addOption ("--graph", "graph.json", "feature graph to draw on top (edges as lines, nodes as dots)");
    args.addOption ("--view", "V", "view direction: x, -x, y, -y, z, -z, iso", "z");
    args.addOption ("--size", "WxH", "image size in pixels, each in [16, 8192]", "1200x900");
    args.addOption ("--point-size", "PX", "splat radius in pixels, 1..64", "auto");
    args.setPositionals ("INPUT", 1, 1);
    if (!args.parse (argc, argv))
      return 0;
    if (!args.has ("output"))
      throw tools::UsageError ("missing -o OUT.png");
    const std::string input = args.positionals ()[0], output = args.get ("output");
    if (std::filesystem::path (output).extension () != ".png")
      throw tools::UsageError (output + ": the output must end in .png");
    int w = 1200, h = 900;
    if (args.has ("size"))
      parseSize (args.get ("size"), w, h);
    const long long point_size = args.getInt ("point-size", 0);
    if (args.has ("point-size") && (point_size < 1 || point_size > kMaxPointSize))
      throw tools::UsageError ("option '--point-size': " + args.get ("point-size") + " must be in 1.." +
                               std::to_string (kMaxPointSize) + " pixels");
    const Eigen::Matrix3f rot = viewRotation (args.get ("view", "z"));
    OutputFiles out;
    out.path (output); // fails now, before the work, when OUTPUT cannot be written
    const std::string graph_path = args.get ("graph");
    if (!graph_path.empty ())
      tools::checkInputFile (graph_path);

    const Scene scene = loadScene (input, args.get ("color-by", "auto"));
    nlohmann::ordered_json graph;
    if (!graph_path.empty ())
      graph = json::parseFile (graph_path);

    // Fit the projected bounding box into the canvas with a margin.
    Eigen::Vector3f lo = Eigen::Vector3f::Constant (std::numeric_limits<float>::infinity ()), hi = -lo;
    for (const auto& p : scene.points) {
      const Eigen::Vector3f q = rot * p;
      lo = lo.cwiseMin (q);
      hi = hi.cwiseMax (q);
    }
    const float margin = 0.04f;
    const float scale = std::min ((1 - 2 * margin) * w / std::max (hi.x () - lo.x (), 1e-30f),
                                  (1 - 2 * margin) * h / std::max (hi.y () - lo.y (), 1e-30f));
    const Eigen::Vector2f offset (0.5f * w - scale * 0.5f * (lo.x () + hi.x ()),
                                  0.5f * h - scale * 0.5f * (lo.y () + hi.y ()));
    auto project = [&] (const Eigen::Vector3f& p) {
      const Eigen::Vector3f q = rot * p;
      return Eigen::Vector3f (offset.x () + scale * q.x (), h - 1 - (offset.y () + scale * q.y ()), q.z ());
    };
    // Splat radius from the density: about the mean spacing in pixels.
    const double area_px = static_cast<double> (scale) * scale * std::max (hi.x () - lo.x (), 1e-30f) *
                           std::max (hi.y () - lo.y (), 1e-30f);
    int radius = static_cast<int> (std::lround (0.8 * std::sqrt (area_px / scene.points.size ())));
    radius = std::max (1, std::min (radius, 6));
    if (args.has ("point-size"))
      radius = static_cast<int> (point_size);

    Canvas canvas (w, h);
    const Eigen::Vector3f light = Eigen::Vector3f (0.3f, 0.5f, 1.0f).normalized ();
    for (std::size_t i = 0; i < scene.points.size (); ++i) {
      const Eigen::Vector3f q = project (scene.points[i]);
      Rgb c = scene.colours[i];
      if (!scene.normals.empty ()) {
        const Eigen::Vector3f n = rot * scene.normals[i];
        const float shade = 0.45f + 0.55f * std::abs (n.normalized ().dot (light));
        if (std::isfinite (shade))
          for (auto& ch : c)
            ch = static_cast<unsigned char> (ch * shade);
      }
      const int cx = static_cast<int> (std::lround (q.x ())), cy = static_cast<int> (std::lround (q.y ()));
      for (int dy = -radius; dy <= radius; ++dy)
        for (int dx = -radius; dx <= radius; ++dx)
          if (dx * dx + dy * dy <= radius * radius)
            canvas.put (cx + dx, cy + dy, q.z (), c);
    }
    if (!graph.is_null ())
      try {
        // Edges: ridges dark red, valleys dark blue, borders dark green (by "kind", else by
        // the sign of the mean curvature); nodes: black dots.
        const auto line = [&] (Eigen::Vector3f a, Eigen::Vector3f b, const Rgb& c) {
          if (!clipToCanvas (a, b, w, h))
            return;
          const int steps = static_cast<int> (std::ceil ((b - a).head<2> ().norm ())) + 1;
          for (int s = 0; s <= steps; ++s) {
            const Eigen::Vector3f p = a + (b - a) * (static_cast<float> (s) / steps);
            for (int d = -1; d <= 1; ++d) {
              canvas.put (static_cast<int> (std::lround (p.x ())) + d, static_cast<int> (std::lround (p.y ())), 0, c,
                          true);
              canvas.put (static_cast<int> (std::lround (p.x ())), static_cast<int> (std::lround (p.y ())) + d, 0, c,
                          true);
            }
          }
        };
        // A point of the file: [x, y, z].
        const auto point = [] (const nlohmann::ordered_json& p) {
          return Eigen::Vector3f (json::asNumber (json::at (p, 0)), json::asNumber (json::at (p, 1)),
                                  json::asNumber (json::at (p, 2)));
        };
        for (const auto& e : json::array (json::at (graph, "edges"))) {
          const nlohmann::ordered_json* kind = json::find (e, "kind");
          const double sign =
              kind && kind->is_number ()
                  ? kind->get<double> ()
                  : (json::at (e, "curvature").is_number () && json::at (e, "curvature").get<double> () < 0 ? -1.0
                                                                                                            : 1.0);
          const Rgb c = sign < 0 ? Rgb{20, 40, 160} : (sign > 0 ? Rgb{170, 20, 20} : Rgb{10, 130, 30});
          const auto& poly = json::array (json::at (e, "polyline"));
          for (std::size_t k = 1; k < poly.size (); ++k)
            line (project (point (poly[k - 1])), project (point (poly[k])), c);
        }
        for (const auto& nd : json::array (json::at (graph, "nodes"))) {
          const Eigen::Vector3f q = project (point (json::at (nd, "position")));
          if (!q.allFinite () || std::abs (q.x ()) > 4.0f * w || std::abs (q.y ()) > 4.0f * h)
            continue;
          for (int dy = -3; dy <= 3; ++dy)
            for (int dx = -3; dx <= 3; ++dx)
              if (dx * dx + dy * dy <= 9)
                canvas.put (static_cast<int> (std::lround (q.x ())) + dx, static_cast<int> (std::lround (q.y ())) + dy,
                            0, {0, 0, 0}, true);
        }
      }
      catch (const json::Error& e) {
        throw InputError (graph_path, std::string ("not a feature graph: ") + e.what ());
      }

    out.writeText (output, encodePng (canvas));
    out.commit ();
    std::cout << "pcl_subsym_render: wrote " << output << " (" << w << "x" << h << ", " << scene.points.size ()
              << " points" << (graph.is_null () ? "" : ", graph") << ")" << std::endl;
    return 0;
  });
}
