cmake_minimum_required(VERSION 3.16)

# C is enabled because Debian's VTK 9.1 config (pulled in by PCL) needs MPI::MPI_C.
project(pcl_subsym VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(PCL_SUBSYM_BUILD_TESTS "Build the GoogleTest suite" ON)
option(PCL_SUBSYM_BUILD_TOOLS "Build the command-line tools" ON)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# The PCL components the library itself uses; visualization stays out of the library
# (it drags in a display) and is only linked by the rendering tool.
set(PCL_SUBSYM_PCL_COMPONENTS common io features search kdtree surface filters
    registration segmentation sample_consensus)
find_package(PCL 1.13 REQUIRED COMPONENTS ${PCL_SUBSYM_PCL_COMPONENTS})
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Boost REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
# JSON (configuration files, reports, ground truth): header-only, Debian's
# nlohmann-json3-dev. ordered_json keeps the members in the order they were written.
find_package(nlohmann_json 3.11 REQUIRED)

# ---------------------------------------------------------------- library
file(GLOB_RECURSE PCL_SUBSYM_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/*.cpp)
list(SORT PCL_SUBSYM_SOURCES)
add_library(pcl_subsym ${PCL_SUBSYM_SOURCES})
add_library(pcl_subsym::pcl_subsym ALIAS pcl_subsym)
target_include_directories(pcl_subsym PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# PCL 1.13 exports plain variables, not targets: forward them as usage requirements.
target_include_directories(pcl_subsym SYSTEM PUBLIC ${PCL_INCLUDE_DIRS})
target_compile_definitions(pcl_subsym PUBLIC ${PCL_DEFINITIONS})
target_link_libraries(pcl_subsym PUBLIC ${PCL_LIBRARIES} Eigen3::Eigen OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)
target_compile_options(pcl_subsym PRIVATE -Wall -Wextra -Wno-unknown-pragmas)
# FLANN opens an OpenMP team around every single-point search; the library's own k-d tree
# (include/pcl_subsym/search/kdtree.h) is instantiated here without OpenMP.
set_source_files_properties(${PROJECT_SOURCE_DIR}/src/search/kdtree.cpp PROPERTIES COMPILE_OPTIONS -fno-openmp)
set_target_properties(pcl_subsym PROPERTIES
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
  EXPORT_NAME pcl_subsym)

# ---------------------------------------------------------------- tools
if(PCL_SUBSYM_BUILD_TOOLS)
  file(GLOB PCL_SUBSYM_TOOL_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tools/pcl_subsym_*.cpp)
  list(SORT PCL_SUBSYM_TOOL_SOURCES)
  add_library(pcl_subsym_tool_common STATIC tools/tool_common.cpp tools/detection_run.cpp tools/output_rows.cpp)
  # The tools' command lines (header-only; only tool_common.cpp includes it).
  find_package(CLI11 2.1 REQUIRED CONFIG)
  target_link_libraries(pcl_subsym_tool_common PUBLIC pcl_subsym PRIVATE CLI11::CLI11)
  target_include_directories(pcl_subsym_tool_common PUBLIC ${PROJECT_SOURCE_DIR}/tools)
  foreach(src ${PCL_SUBSYM_TOOL_SOURCES})
    get_filename_component(tool ${src} NAME_WE)
    add_executable(${tool} ${src})
    target_link_libraries(${tool} PRIVATE pcl_subsym_tool_common)
    target_compile_options(${tool} PRIVATE -Wall -Wextra -Wno-unknown-pragmas)
    set_target_properties(${tool} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
    install(TARGETS ${tool} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  endforeach()
endif()

# ---------------------------------------------------------------- scorer
option(PCL_SUBSYM_BUILD_BENCH "Build the benchmark programs under bench/" ON)
# The detection scorer (tests/scoring/), shared by the tests and the bench;
# not installed. It sits in a subfolder so the tests/*.cpp glob below does not take it.
if(PCL_SUBSYM_BUILD_BENCH OR PCL_SUBSYM_BUILD_TESTS)
  add_library(pcl_subsym_scorer STATIC tests/scoring/scorer.cpp)
  target_link_libraries(pcl_subsym_scorer PUBLIC pcl_subsym)
  target_include_directories(pcl_subsym_scorer PUBLIC ${PROJECT_SOURCE_DIR}/tests)
  target_compile_options(pcl_subsym_scorer PRIVATE -Wall -Wextra -Wno-unknown-pragmas)
endif()

# ---------------------------------------------------------------- benchmarks
if(PCL_SUBSYM_BUILD_BENCH)
  file(GLOB PCL_SUBSYM_BENCH_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/bench/bench_*.cpp)
  foreach(src ${PCL_SUBSYM_BENCH_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(pcl_subsym_${name} ${src})
    target_link_libraries(pcl_subsym_${name} PRIVATE pcl_subsym pcl_subsym_scorer)
    set_target_properties(pcl_subsym_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
  endforeach()
endif()

# ---------------------------------------------------------------- tests
if(PCL_SUBSYM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  file(GLOB PCL_SUBSYM_TEST_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/*.cpp)
  list(SORT PCL_SUBSYM_TEST_SOURCES)
  add_executable(pcl_subsym_tests ${PCL_SUBSYM_TEST_SOURCES})
  target_link_libraries(pcl_subsym_tests PRIVATE pcl_subsym pcl_subsym_scorer GTest::gtest GTest::gtest_main)
  target_include_directories(pcl_subsym_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(pcl_subsym_tests PRIVATE
    PCL_SUBSYM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    PCL_SUBSYM_TOOL_DIR="${PROJECT_BINARY_DIR}/bin"
    PCL_SUBSYM_REAL_DIR="${PROJECT_SOURCE_DIR}/../shared/real")
  if(PCL_SUBSYM_BUILD_TOOLS)
    foreach(src ${PCL_SUBSYM_TOOL_SOURCES})
      get_filename_component(tool ${src} NAME_WE)
      add_dependencies(pcl_subsym_tests ${tool})
    endforeach()
  endif()
  if(PCL_SUBSYM_BUILD_BENCH)
    add_dependencies(pcl_subsym_tests pcl_subsym_bench_score) # Scorer.BenchScoreTool*
  endif()
  gtest_discover_tests(pcl_subsym_tests DISCOVERY_TIMEOUT 60
    WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
  # The tile runner on Dask (Debian's python3-distributed is a /usr/bin/python3 package;
  # another python3 first on PATH would not see it, hence the absolute path).
  add_test(NAME RunTiles.Dask
    COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/test_run_tiles.py ${PROJECT_BINARY_DIR}/bin)
  set_tests_properties(RunTiles.Dask PROPERTIES TIMEOUT 180
    SKIP_REGULAR_EXPRESSION "skipped: python3-distributed is not installed")
  # find_package(pcl_subsym) from a downstream project against an install prefix.
  add_test(NAME Downstream.FindPackageAndLink
    COMMAND bash ${PROJECT_SOURCE_DIR}/tests/downstream/run.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
endif()

# ---------------------------------------------------------------- install + export
install(TARGETS pcl_subsym EXPORT pcl_subsymTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/pcl_subsym DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
set(PCL_SUBSYM_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/pcl_subsym)
install(EXPORT pcl_subsymTargets NAMESPACE pcl_subsym:: DESTINATION ${PCL_SUBSYM_CMAKE_DIR})
configure_package_config_file(cmake/pcl_subsymConfig.cmake.in
  ${PROJECT_BINARY_DIR}/pcl_subsymConfig.cmake INSTALL_DESTINATION ${PCL_SUBSYM_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/pcl_subsymConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/pcl_subsymConfig.cmake
  ${PROJECT_BINARY_DIR}/pcl_subsymConfigVersion.cmake DESTINATION ${PCL_SUBSYM_CMAKE_DIR})

# ---------------------------------------------------------------- fuzzing
option(PCL_SUBSYM_FUZZ "Build the libFuzzer harnesses of the file loaders (fuzz/, clang only)" OFF)
if(PCL_SUBSYM_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "PCL_SUBSYM_FUZZ=ON needs clang (libFuzzer is part of clang), but the C++ "
      "compiler is ${CMAKE_CXX_COMPILER_ID} (${CMAKE_CXX_COMPILER}): configure with "
      "-DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang in a fresh build directory")
  endif()
  add_subdirectory(fuzz)
endif()
