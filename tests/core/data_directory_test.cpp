#include <nyqvol/core/data_directory.h>

#include <catch2/catch.hpp>

#include <cstdlib>
#include <filesystem>

using namespace nyqvol;
namespace fs = std::filesystem;

TEST_CASE("the data folder is $NYQVOL_DATA_DIR when it names a folder, else the build tree's data",
          "[data_directory]") {
  const fs::path source = NYQVOL_TEST_DATA_DIR;
  ::setenv("NYQVOL_DATA_DIR", source.c_str(), 1);
  CHECK(fs::equivalent(dataDirectory(), source));
  // A variable naming no folder is passed over: a build tree finds its source tree's data.
  ::setenv("NYQVOL_DATA_DIR", (source / "no_such_folder").c_str(), 1);
  const fs::path fallback = dataDirectory();
  CHECK(fs::is_directory(fallback / "tf"));
  CHECK(fs::equivalent(fallback, source));
  ::unsetenv("NYQVOL_DATA_DIR");
  CHECK(fs::equivalent(dataDirectory(), source));
}
