// Uses the installed library: parameters, JSON and the PCL-typed loader's scale figures.
#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/pipeline/parameters.h>
#include <pcl_subsym/point_types.h>

#include <nlohmann/json.hpp>

#include <iostream>

int
main ()
{
  pcl::PointCloud<pcl::PointNormal> cloud;
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 10; ++j) {
      pcl::PointNormal p;
      p.x = static_cast<float> (i);
      p.y = static_cast<float> (j);
      p.z = 0.0f;
      cloud.push_back (p);
    }
  const pcl_subsym::ScaleInfo s = pcl_subsym::computeScale (cloud);
  pcl_subsym::Parameters params;
  pcl_subsym::SignedCurvature c;
  c.kmax = 1.0f;
  // The parameters as JSON, read back through the checked accessors.
  namespace json = pcl_subsym::json;
  const nlohmann::ordered_json config = json::parse (json::dump (params.toJson ()));
  const long long k = json::asInt (json::at (json::at (config, "normals"), "k"));
  std::cout << "spacing " << s.spacing << " k " << params.normals.k << " (JSON " << k << ") kmax " << c.kmax
            << std::endl;
  return (s.spacing > 0.99 && s.spacing < 1.01 && k == params.normals.k) ? 0 : 1;
}
