# libFuzzer harnesses of the file loaders (PCL_SUBSYM_FUZZ=ON, clang only); run them
# with scripts/fuzz.sh.
#
# Only the sources the loaders need are compiled again, instrumented, into one static
# library: cloud_io (PCD, PLY, OBJ, XYZ), json_util and parameters (the --config reader),
# seeds_io and, once it exists, las_io. graph_io stays out: it pulls in the feature
# graph and reads no user file.

# ASan + UBSan on everything we compile, and coverage for libFuzzer (fuzzer-no-link: the
# library has no main; the executables link the fuzzer's). A UB report aborts the run
# (no-recover) so it becomes an artifact. asserts stay on (-UNDEBUG, and libstdc++'s
# bounds checks) whatever the build type: a failed assert is a finding too. UBSan's vptr
# check stays on: it does not trip on PCL's uninstrumented shared libraries.
set(PCL_SUBSYM_FUZZ_SANITIZERS address,undefined)
set(PCL_SUBSYM_FUZZ_COMPILE_OPTIONS
  -fsanitize=fuzzer-no-link,${PCL_SUBSYM_FUZZ_SANITIZERS} -fno-sanitize-recover=undefined
  -fno-omit-frame-pointer -UNDEBUG -D_GLIBCXX_ASSERTIONS)
set(PCL_SUBSYM_FUZZ_LINK_OPTIONS -fsanitize=fuzzer,${PCL_SUBSYM_FUZZ_SANITIZERS})

set(PCL_SUBSYM_FUZZ_LIB_SOURCES
  ${PROJECT_SOURCE_DIR}/src/io/cloud_io.cpp
  ${PROJECT_SOURCE_DIR}/src/features/normal_orientation.cpp
  ${PROJECT_SOURCE_DIR}/src/io/json_util.cpp
  ${PROJECT_SOURCE_DIR}/src/io/seeds_io.cpp
  ${PROJECT_SOURCE_DIR}/src/pipeline/parameters.cpp
  ${PROJECT_SOURCE_DIR}/src/search/kdtree.cpp)
# The loaders search through the library's k-d tree, whose one translation unit is
# compiled without OpenMP (see include/pcl_subsym/search/kdtree.h); source properties
# are per directory, so this directory says it again.
set_source_files_properties(${PROJECT_SOURCE_DIR}/src/search/kdtree.cpp PROPERTIES COMPILE_OPTIONS -fno-openmp)
set(PCL_SUBSYM_FUZZ_HAVE_LAS OFF)
if(EXISTS ${PROJECT_SOURCE_DIR}/src/io/las_io.cpp)
  list(APPEND PCL_SUBSYM_FUZZ_LIB_SOURCES ${PROJECT_SOURCE_DIR}/src/io/las_io.cpp)
  set(PCL_SUBSYM_FUZZ_HAVE_LAS ON)
else()
  message(STATUS "pcl_subsym fuzz: src/io/las_io.cpp not found, fuzz_las not built")
endif()

add_library(pcl_subsym_fuzz_io STATIC ${PCL_SUBSYM_FUZZ_LIB_SOURCES})
target_include_directories(pcl_subsym_fuzz_io PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_include_directories(pcl_subsym_fuzz_io SYSTEM PUBLIC ${PCL_INCLUDE_DIRS})
target_compile_definitions(pcl_subsym_fuzz_io PUBLIC ${PCL_DEFINITIONS})
# OpenMP: libgomp, not the libomp that find_package(OpenMP) picks for clang. PCL's
# libraries are built by GCC against libgomp; with libomp linked too the process has two
# runtimes, libomp serves the nested single-thread parallel regions of FLANN's searches
# and keeps some 300 blocks per cloud it never frees, so libFuzzer runs a leak scan after
# every input (a third of the speed) and the RSS grows. With -fopenmp=libgomp clang
# generates no OpenMP code (our parallel loops run on one thread, as a fuzzer wants)
# and links only libgomp, the runtime of the release build.
target_link_libraries(pcl_subsym_fuzz_io PUBLIC ${PCL_LIBRARIES} Eigen3::Eigen nlohmann_json::nlohmann_json)
target_compile_options(pcl_subsym_fuzz_io PUBLIC -fopenmp=libgomp)
target_link_options(pcl_subsym_fuzz_io PUBLIC -fopenmp=libgomp)
target_compile_options(pcl_subsym_fuzz_io PUBLIC ${PCL_SUBSYM_FUZZ_COMPILE_OPTIONS})
target_compile_options(pcl_subsym_fuzz_io PRIVATE -Wall -Wextra -Wno-unknown-pragmas)

set(PCL_SUBSYM_FUZZ_TARGETS)
function(pcl_subsym_add_fuzzer name source)
  add_executable(fuzz_${name} ${source})
  target_link_libraries(fuzz_${name} PRIVATE pcl_subsym_fuzz_io)
  target_link_options(fuzz_${name} PRIVATE ${PCL_SUBSYM_FUZZ_LINK_OPTIONS})
  target_compile_options(fuzz_${name} PRIVATE -Wall -Wextra -Wno-unknown-pragmas)
  set_target_properties(fuzz_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
  set(PCL_SUBSYM_FUZZ_TARGETS ${PCL_SUBSYM_FUZZ_TARGETS} fuzz_${name} PARENT_SCOPE)
endfunction()

# One cloud harness per format: loadCloud picks the reader by the file's extension.
foreach(ext pcd ply obj xyz)
  pcl_subsym_add_fuzzer(${ext} fuzz_cloud.cpp)
  target_compile_definitions(fuzz_${ext} PRIVATE "FUZZ_EXTENSION=\".${ext}\"")
endforeach()
pcl_subsym_add_fuzzer(config fuzz_config.cpp)
pcl_subsym_add_fuzzer(seeds fuzz_seeds.cpp)
if(PCL_SUBSYM_FUZZ_HAVE_LAS)
  pcl_subsym_add_fuzzer(las fuzz_las.cpp)
endif()

# `cmake --build BUILD --target fuzzers` builds the harnesses and nothing else.
add_custom_target(fuzzers DEPENDS ${PCL_SUBSYM_FUZZ_TARGETS})
