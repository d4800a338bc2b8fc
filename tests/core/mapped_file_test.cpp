// MappedFile (core/mapped_file.h): a byte range of a file mapped read-only, at any offset, with
// zeros after it that belong to no file, and the file's size and modification time; refusals.
#include "support/files.h"

#include <nyqvol/core/fwd.h>
#include <nyqvol/core/mapped_file.h>

#include <catch2/catch.hpp>

#include <sys/stat.h>
#include <unistd.h>

#include <string>

using namespace nyqvol;
using namespace nyqvol::test;

namespace {

std::string errorOf(const fs::path& path, std::uint64_t offset, std::uint64_t length) {
  try {
    MappedFile m(path, offset, length);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("a mapped range holds the file's bytes from any offset, then zeros past its end", "[mapped_file]") {
  const fs::path dir = freshFolder("mapped_file", "bytes");
  const long page = ::sysconf(_SC_PAGESIZE);
  // Two pages exactly: the file ends at a page boundary, where a read past it would fault.
  std::string bytes(std::size_t(2 * page), '\0');
  for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = char(i * 7 + 3);
  writeText(dir / "f.bin", bytes);
  for (const std::uint64_t offset :
       {std::uint64_t(0), std::uint64_t(1), std::uint64_t(page - 1), std::uint64_t(page), std::uint64_t(page + 37)}) {
    INFO("offset " << offset);
    const std::uint64_t length = bytes.size() - offset;
    const MappedFile m(dir / "f.bin", offset, length);
    CHECK(m.size() == length);
    CHECK(m.fileSize() == bytes.size());
    CHECK(std::string(reinterpret_cast<const char*>(m.data()), length) == bytes.substr(std::size_t(offset)));
    for (std::size_t k = 0; k < MappedFile::kDefaultSlackBytes; ++k) CHECK(m.data()[length + k] == 0);
  }
  // A range inside the file.
  const MappedFile inner(dir / "f.bin", 10, 20);
  CHECK(std::string(reinterpret_cast<const char*>(inner.data()), 20) == bytes.substr(10, 20));

  struct stat st {};
  REQUIRE(::stat((dir / "f.bin").c_str(), &st) == 0);
  CHECK(inner.modifiedNs() == std::int64_t(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec);
  // An empty range maps only the zeros.
  const MappedFile empty(dir / "f.bin", std::uint64_t(bytes.size()), 0);
  CHECK(empty.data()[0] == 0);
}

TEST_CASE("a range the file does not hold, and what is not a regular file, are refused by name", "[mapped_file]") {
  const fs::path dir = freshFolder("mapped_file", "refused");
  writeText(dir / "f.bin", std::string(100, 'x'));
  CHECK_THAT(errorOf(dir / "f.bin", 10, 91), Catch::Contains("f.bin': truncated: 100 bytes"));
  CHECK_THAT(errorOf(dir / "f.bin", 101, 0), Catch::Contains("truncated"));
  CHECK_THAT(errorOf(dir / "missing.bin", 0, 1), Catch::Contains("missing.bin': no such file"));
  CHECK_THAT(errorOf(dir, 0, 1), Catch::Contains("folder"));
  CHECK(errorOf(dir / "f.bin", 0, 100).empty());
}
