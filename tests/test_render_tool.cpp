/*
 * pcl_subsym_render: runs headless (no display) and draws something.
 */
#include <gtest/gtest.h>

#include "tool_runner.h"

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
  EXPECT_GT (s.non_white, 0.5);  // the wall fills most of the frame
  EXPECT_GT (s.colours, 15u);    // 15 windows in distinct colours plus the grey wall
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
