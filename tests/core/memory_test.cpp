#include <nyqvol/core/memory.h>

#include <catch2/catch.hpp>

#include <stdexcept>
#include <string>

using namespace nyqvol;

TEST_CASE("the memory available is known here and checkMemory refuses more than it", "[memory]") {
  const double available = availableMemoryBytes();
  CHECK(available > 0.0);  // Linux reports physical memory
  CHECK_NOTHROW(checkMemory(1024.0, "a small render"));
  try {
    checkMemory(available * 4.0 + 1e12, "a huge render");
    FAIL("no refusal");
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    CHECK(m.find("a huge render") == 0);
    CHECK(m.find("GiB") != std::string::npos);
  }
}
