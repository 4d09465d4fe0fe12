/*
 * pcl_subsym_render: runs headless (no display) and draws something.
 */
#include "../tools/palette.h"

#include <algorithm>
#include <array>
#include <set>
#include <gtest/gtest.h>

#include "tool_runner.h"

#include <pcl_subsym/point_types.h>

#include <pcl/io/pcd_io.h>

#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGReader.h>

#include <cstdlib>
#include <set>

using namespace pcl_subsym::test;

namespace
{
struct PngStats
{
  int width = 0, height = 0;
  double non_white = 0.0;
  std::size_t colours = 0;
};

PngStats
stats (const std::string& path)
{
  vtkNew<vtkPNGReader> reader;
  reader->SetFileName (path.c_str ());
  reader->Update ();
  vtkImageData* img = reader->GetOutput ();
  int dims[3];
  img->GetDimensions (dims);
  PngStats s;
  s.width = dims[0];
  s.height = dims[1];
  const int comps = img->GetNumberOfScalarComponents ();
  const auto* px = static_cast<const unsigned char*> (img->GetScalarPointer ());
  std::set<int> colours;
  std::size_t non_white = 0;
  const std::size_t n = static_cast<std::size_t> (dims[0]) * dims[1];
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char* p = px + i * comps;
    non_white += !(p[0] == 255 && p[1] == 255 && p[2] == 255);
    colours.insert ((p[0] >> 3) << 10 | (p[1] >> 3) << 5 | (p[2] >> 3));
  }
  s.non_white = static_cast<double> (non_white) / n;
  s.colours = colours.size ();
  return s;
}
} // namespace

TEST (RenderTool, DrawsTheInstancesOfASceneHeadless)
{
  ScratchDir dir ("render");
  const std::string truth = std::string (PCL_SUBSYM_SOURCE_DIR) + "/sample_clouds/facade_clean_truth.pcd";
  // No display: make sure nothing could use one.
  ::unsetenv ("DISPLAY");
  const RunResult r =
      runTool ("pcl_subsym_render", "--view z --size 400x300 " + quote (truth) + " -o " + quote (dir.file ("f.png")));
  ASSERT_EQ (r.exit_code, 0) << r.err << r.out;
  const PngStats s = stats (dir.file ("f.png"));
  EXPECT_EQ (s.width, 400);
  EXPECT_EQ (s.height, 300);
  EXPECT_GT (s.non_white, 0.5); // the wall fills most of the frame
  EXPECT_GT (s.colours, 15u);   // 15 windows in distinct colours plus the grey wall
}

TEST (RenderTool, RejectsBadArguments)
{
  ScratchDir dir ("render");
  const std::string truth = std::string (PCL_SUBSYM_SOURCE_DIR) + "/sample_clouds/facade_clean_truth.pcd";
  RunResult r = runTool ("pcl_subsym_render", quote (truth) + " -o " + quote (dir.file ("f.jpg")));
  EXPECT_EQ (r.exit_code, 2);
  r = runTool ("pcl_subsym_render", quote (truth) + " -o " + quote (dir.file ("f.png")) + " --color-by nosuchfield");
  EXPECT_EQ (r.exit_code, 2);
  EXPECT_NE (r.err.find ("no field 'nosuchfield'"), std::string::npos) << r.err;
  r = runTool ("pcl_subsym_render", quote (dir.file ("missing.pcd")) + " -o " + quote (dir.file ("f.png")));
  EXPECT_EQ (r.exit_code, 2);
  EXPECT_EQ (r.err.rfind ("error: " + dir.file ("missing.pcd") + ": no such file", 0), 0u) << r.err;
  EXPECT_EQ (dir.count (), 0u);
}

TEST (RenderTool, TextureTravelsThroughTheCorrespondences)
{
  // Two unit squares of one group, the second's u v w pointing at the first (x − 2): the
  // texture painted on the first through u v w must reappear on the second.
  ScratchDir dir ("render_texture");
  pcl::PointCloud<pcl_subsym::PointInstanceLabel> labels;
  for (int copy = 0; copy < 2; ++copy)
    for (int i = 0; i < 200; ++i)
      for (int j = 0; j < 200; ++j) {
        pcl_subsym::PointInstanceLabel p;
        p.x = 2.0f * copy + i / 199.0f;
        p.y = j / 199.0f;
        p.z = 0.0f;
        p.label = static_cast<std::uint32_t> (copy + 1);
        p.group = 0;
        p.u = i / 199.0f;
        p.v = p.y;
        p.w = 0.0f;
        labels.push_back (p);
      }
  ASSERT_EQ (pcl::io::savePCDFileBinary (dir.file ("labels.pcd"), labels), 0);
  ::unsetenv ("DISPLAY");
  const RunResult r =
      runTool ("pcl_subsym_render", "--color-by texture --view z --size 600x200 " + quote (dir.file ("labels.pcd")) +
                                        " -o " + quote (dir.file ("t.png")));
  ASSERT_EQ (r.exit_code, 0) << r.err;
  vtkNew<vtkPNGReader> reader;
  reader->SetFileName (dir.file ("t.png").c_str ());
  reader->Update ();
  vtkImageData* img = reader->GetOutput ();
  int dims[3];
  img->GetDimensions (dims);
  const int comps = img->GetNumberOfScalarComponents ();
  const auto* px = static_cast<const unsigned char*> (img->GetScalarPointer ());
  std::set<int> left, right;
  for (int y = 0; y < dims[1]; ++y)
    for (int x = 0; x < dims[0]; ++x) {
      const unsigned char* p = px + (static_cast<std::size_t> (y) * dims[0] + x) * comps;
      if (p[0] == 255 && p[1] == 255 && p[2] == 255)
        continue;
      (x < dims[0] / 2 ? left : right).insert (p[0] << 16 | p[1] << 8 | p[2]);
    }
  EXPECT_GE (left.size (), 8u) << "the texture has cells";
  EXPECT_EQ (left, right) << "the second square carries the first one's texture";
  // Without u v w the mode refuses.
  const std::string truth = std::string (PCL_SUBSYM_SOURCE_DIR) + "/sample_clouds/facade_clean_truth.pcd";
  EXPECT_EQ (runTool ("pcl_subsym_render", "--color-by texture " + quote (truth) + " -o " + quote (dir.file ("u.png")))
                 .exit_code,
             2);
}

TEST (RenderTool, EveryLabelColourIsToldFromTheUnlabelledGrey)
{
  const auto grey = pcl_subsym::tools::labelColour (0);
  EXPECT_EQ (grey, (std::array<std::uint8_t, 3>{160, 160, 160}));
  std::set<std::array<std::uint8_t, 3>> seen;
  for (long id = 1; id <= 200; ++id) {
    const auto c = pcl_subsym::tools::labelColour (id);
    EXPECT_GE (*std::max_element (c.begin (), c.end ()) - *std::min_element (c.begin (), c.end ()), 40) << "id " << id;
    seen.insert (c);
  }
  EXPECT_EQ (seen.size (), 200u) << "the first 200 labels have 200 colours";
  EXPECT_EQ (pcl_subsym::tools::labelColour (1), (std::array<std::uint8_t, 3>{77, 175, 74})); // Glasbey's first
}
