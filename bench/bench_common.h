/*
 * pcl_subsym — what the scoring programs of bench/ (pcl_subsym_bench_score,
 * pcl_subsym_bench_apply) share: their exit contract. Not installed.
 */
#pragma once

#include <pcl_subsym/io/input_error.h>

#include <functional>
#include <iostream>
#include <stdexcept>
#include <string>

namespace pcl_subsym
{
namespace bench
{

/** \brief Bad usage of a scoring program: reported with the program's usage text. */
struct Usage : std::runtime_error
{
  explicit Usage (const std::string& what) : std::runtime_error (what) {}
};

/** \brief Run a scoring program's body under its exit contract:
  *  - Usage → `error: …` and usage on stderr, exit 2;
  *  - InputError → `error: FILE: problem`, exit 2;
  *  - any other std::exception → `error: internal: …`, exit 1;
  *  - otherwise the body's return value. */
inline int
runScoring (const char* usage, const std::function<int ()>& body)
{
  try {
    return body ();
  }
  catch (const Usage& e) {
    std::cerr << "error: " << e.what () << "\n" << usage;
    return 2;
  }
  catch (const InputError& e) {
    std::cerr << "error: " << e.what () << std::endl;
    return 2;
  }
  catch (const std::exception& e) {
    std::cerr << "error: internal: " << e.what () << std::endl;
    return 1;
  }
}

} // namespace bench
} // namespace pcl_subsym
