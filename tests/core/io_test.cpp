#include <nyqvol/core/io.h>

#include <catch2/catch.hpp>

#include "support/files.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace nyqvol;

namespace {

/// An empty folder of its own for each test case (ctest runs cases in parallel processes).
fs::path freshFolder(const std::string& name) { return test::freshFolder("io_test", name); }

std::vector<std::string> listFolder(const fs::path& dir) { return test::folderEntries(dir); }

void writeRaw(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
}

}  // namespace

TEST_CASE("writeTextFile writes the text and replaces an existing file", "[io]") {
  const fs::path dir = freshFolder("write_text");
  const fs::path file = dir / "notes.json";
  writeTextFile(file, "{\"a\": 1}\n");
  CHECK(readFile(file) == "{\"a\": 1}\n");
  writeTextFile(file, "second");
  CHECK(readFile(file) == "second");
  // Only the target remains: the temporary was renamed, not copied.
  CHECK(listFolder(dir) == std::vector<std::string>{"notes.json"});
}

TEST_CASE("readFile returns binary contents unchanged", "[io]") {
  const fs::path dir = freshFolder("binary");
  const std::string bytes("a\0b\r\n\xff", 6);
  writeRaw(dir / "blob.raw", bytes);
  CHECK(readFile(dir / "blob.raw") == bytes);
}

TEST_CASE("writeAtomically leaves no file when the callback throws", "[io]") {
  const fs::path dir = freshFolder("atomic_throw");
  const fs::path file = dir / "image.png";
  REQUIRE_THROWS_AS(writeAtomically(file,
                                    [](const fs::path& tmp) {
                                      writeRaw(tmp, "partial");  // a half-written file exists now
                                      throw std::runtime_error("disk full");
                                    }),
                    std::runtime_error);
  CHECK(listFolder(dir).empty());
}

TEST_CASE("writeAtomically keeps the old file when a rewrite fails", "[io]") {
  const fs::path dir = freshFolder("atomic_keep");
  const fs::path file = dir / "stats.json";
  writeTextFile(file, "old");
  REQUIRE_THROWS_AS(writeAtomically(file,
                                    [](const fs::path& tmp) {
                                      writeRaw(tmp, "new but broken");
                                      throw InputError("encoder failed");
                                    }),
                    InputError);
  CHECK(readFile(file) == "old");
  CHECK(listFolder(dir) == std::vector<std::string>{"stats.json"});
}

TEST_CASE("writeAtomically hands the callback a temporary beside the target with its extension", "[io]") {
  const fs::path dir = freshFolder("atomic_tmp");
  const fs::path file = dir / "render.exr";
  fs::path seen;
  writeAtomically(file, [&](const fs::path& tmp) {
    seen = tmp;
    writeRaw(tmp, "x");
  });
  CHECK(seen.parent_path() == dir);
  CHECK(seen.extension() == ".exr");
  CHECK(seen != file);
  CHECK_FALSE(fs::exists(seen));
  CHECK(readFile(file) == "x");
}

TEST_CASE("temporaryPathFor gives a fresh name each call", "[io]") {
  const fs::path file = fs::path("out") / "a.png";
  const fs::path t1 = temporaryPathFor(file);
  const fs::path t2 = temporaryPathFor(file);
  CHECK(t1 != t2);
  CHECK(t1.parent_path() == fs::path("out"));
  CHECK(t1.extension() == ".png");
}

TEST_CASE("writeTextFile into a missing folder throws and creates nothing", "[io]") {
  const fs::path dir = freshFolder("missing_folder");
  const fs::path file = dir / "no" / "such" / "folder.txt";
  REQUIRE_THROWS_AS(writeTextFile(file, "text"), InputError);
  CHECK(listFolder(dir).empty());
}

TEST_CASE("readFile errors name the path", "[io]") {
  const fs::path dir = freshFolder("read_errors");
  const fs::path missing = dir / "missing.json";
  REQUIRE_THROWS_AS(readFile(missing), InputError);
  REQUIRE_THROWS_WITH(readFile(missing), Catch::Contains(missing.string()));
  REQUIRE_THROWS_AS(readFile(dir), InputError);
  REQUIRE_THROWS_WITH(readFile(dir), Catch::Contains(dir.string()));
}

TEST_CASE("checkOutputFolder rejects missing folders, files as folders and folders as targets", "[io]") {
  const fs::path dir = freshFolder("check_folder");
  writeRaw(dir / "file.txt", "x");
  CHECK_NOTHROW(checkOutputFolder(dir / "new.png"));
  REQUIRE_THROWS_AS(checkOutputFolder(dir / "missing" / "new.png"), InputError);
  REQUIRE_THROWS_WITH(checkOutputFolder(dir / "missing" / "new.png"), Catch::Contains("does not exist"));
  REQUIRE_THROWS_AS(checkOutputFolder(dir / "file.txt" / "new.png"), InputError);
  REQUIRE_THROWS_AS(checkOutputFolder(dir), InputError);
  REQUIRE_THROWS_AS(checkOutputFolder(fs::path()), InputError);
}

TEST_CASE("temporary names fit the 255-byte name limit and keep whole UTF-8 characters", "[io]") {
  const std::string stem249(245, 'n');  // with ".png": a legal 249-byte name
  const fs::path t = temporaryPathFor(fs::path("out") / (stem249 + ".png"));
  CHECK(t.filename().string().size() <= kMaxNameBytes);
  CHECK(t.extension() == ".png");
  std::string accented;
  for (int i = 0; i < 120; ++i) accented += "\xC3\xA9";  // 'é', two bytes each
  const std::string name = hiddenNameWithin(accented, ".tmp-123-4", ".tif");
  CHECK(name.size() <= kMaxNameBytes);
  const std::string kept = name.substr(1, name.size() - 1 - std::string(".tmp-123-4.tif").size());
  CHECK(kept.size() % 2 == 0);  // no half character
  CHECK(kept == accented.substr(0, kept.size()));
}

TEST_CASE("writeTextFile writes a file whose name is 249 bytes long", "[io]") {
  const fs::path dir = freshFolder("long_name");
  const fs::path file = dir / (std::string(245, 'x') + ".txt");
  writeTextFile(file, "long");
  CHECK(readFile(file) == "long");
}
