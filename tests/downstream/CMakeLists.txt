# A downstream PCL project that uses an installed pcl_subsym through find_package.
cmake_minimum_required(VERSION 3.16)
project(pcl_subsym_downstream C CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(pcl_subsym 0.1 REQUIRED)
add_executable(downstream main.cpp)
target_link_libraries(downstream PRIVATE pcl_subsym::pcl_subsym)
