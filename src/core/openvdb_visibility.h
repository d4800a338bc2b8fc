// Included before anything else in every file of the library (src/CMakeLists.txt, -include): the
// library is built with hidden visibility, but OpenVDB's own templates must keep the default
// visibility they have everywhere else. OpenVDB 10's grid and tree templates keep state in
// static members (Tree::sTreeTypeName, read by openvdb::initialize() as it registers the grid
// types); hidden copies of them in libnyqvol crash initialize() (OpenVDB issue 1583, fixed in
// OpenVDB 11). A class's visibility is fixed where it is first declared, so OpenVDB's core
// headers are read here first, under default visibility.
#pragma once

#pragma GCC visibility push(default)
#include <openvdb/openvdb.h>
#pragma GCC visibility pop
