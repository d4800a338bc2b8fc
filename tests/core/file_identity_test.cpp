#include <nyqvol/core/file_identity.h>
#include <nyqvol/core/fwd.h>

#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <string>

using namespace nyqvol;
namespace fs = std::filesystem;

namespace {

fs::path freshDir(const std::string& name) {
  const fs::path dir = fs::path(NYQVOL_TEST_TMP_DIR) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

void touch(const fs::path& p) { std::ofstream(p) << "x"; }

std::string refusal(const std::vector<RolePath>& outputs, const std::vector<RolePath>& inputs) {
  try {
    checkOutputsAreNotInputs(outputs, inputs);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("an output that is an input by another spelling, a hard link or a symlink is refused", "[file_identity]") {
  const fs::path dir = freshDir("file_identity_links");
  const fs::path in = dir / "volume.raw";
  touch(in);
  fs::create_hard_link(in, dir / "hard.raw");
  fs::create_symlink(in, dir / "soft.raw");
  for (const fs::path& out : {dir / "." / "volume.raw", dir / "hard.raw", dir / "soft.raw"}) {
    const std::string message = refusal({{"--out", out}}, {{"the volume", in}});
    INFO(out);
    CHECK(message.find("(--out) is the same file as") != std::string::npos);
    CHECK(message.find("(the volume)") != std::string::npos);
  }
}

TEST_CASE("two outputs that do not exist yet but name one file are refused, and distinct files pass",
          "[file_identity]") {
  const fs::path dir = freshDir("file_identity_new");
  fs::create_directories(dir / "sub");
  CHECK(refusal({{"--out", dir / "a.png"}, {"--stats", dir / "sub" / ".." / "a.png"}}, {}).find("(--out)") !=
        std::string::npos);
  touch(dir / "in.raw");
  CHECK_NOTHROW(checkOutputsAreNotInputs({{"--out", dir / "a.png"}, {"--stats", dir / "a.json"}},
                                         {{"the volume", dir / "in.raw"}}));
  // Inputs that do not exist, and empty paths, are left to their readers.
  CHECK_NOTHROW(checkOutputsAreNotInputs({{"--out", dir / "b.png"}, {"--stats", {}}},
                                         {{"the camera", dir / "missing.json"}, {"the tf", {}}}));
}
