/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * InputError, where the readers' users have always included it from. It is one of the
 * library's errors (pcl_subsym/error.h: the rule, and the other kinds).
 */
#pragma once

#include <pcl_subsym/error.h>
