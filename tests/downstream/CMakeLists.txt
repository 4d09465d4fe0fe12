# A downstream PCL project that uses an installed pcl_subsym through find_package.
# (C as well as CXX: VTK's MPI::MPI_C, which PCL's config pulls in on Debian 12, needs it.)
cmake_minimum_required(VERSION 3.16)
project(pcl_subsym_downstream C CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(pcl_subsym 0.1 REQUIRED)
add_executable(downstream main.cpp)
target_link_libraries(downstream PRIVATE pcl_subsym::pcl_subsym)
# The discrete detection composed from the classes by hand.
add_executable(compose compose.cpp)
target_link_libraries(compose PRIVATE pcl_subsym::pcl_subsym)
target_compile_options(compose PRIVATE -Wall -Wextra -Wno-unknown-pragmas)
