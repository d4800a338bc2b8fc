// OpenVDB grid classes: a level set's signed distances are not densities.
#include "support/files.h"

#include <nyqvol/data/vdb_grid.h>
#include <nyqvol/data/volume.h>

#include <catch2/catch.hpp>

#include <openvdb/io/File.h>
#include <openvdb/tools/LevelSetSphere.h>

#include <filesystem>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using namespace nyqvol::test;

namespace {

void writeGrid(const fs::path& path, openvdb::GridBase::Ptr grid) {
  openvdb::io::File file(path.string());
  file.write(openvdb::GridCPtrVec{grid});
  file.close();
}

}  // namespace

TEST_CASE("a level-set .vdb loads as the fog volume of its inside and says so", "[vdb]") {
  nyqvol::initializeOpenVdb();
  const fs::path dir = freshFolder("vdb_grid_class", "level-set");
  constexpr float kRadius = 6.0f, kVoxel = 0.5f, kHalfWidth = 3.0f;  // narrow band of 3 voxels
  openvdb::FloatGrid::Ptr sphere = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
      kRadius, openvdb::Vec3f(1.0f, 2.0f, 3.0f), kVoxel, kHalfWidth);
  sphere->setName("surface");
  REQUIRE(sphere->getGridClass() == openvdb::GRID_LEVEL_SET);
  writeGrid(dir / "sphere.vdb", sphere);

  const nyqvol::Volume v = nyqvol::loadVolume(dir / "sphere.vdb");
  CHECK_THAT(v.loadNote(), Contains("level set") && Contains("fog volume"));
  // Densities now: 0 outside, 1 deep inside; the distances ran from -1.5 to +1.5.
  CHECK(v.minValue() == Approx(0.0f).margin(1e-6));
  CHECK(v.maxValue() == Approx(1.0f).margin(1e-6));
  const auto acc = v.data().grid->getConstAccessor();
  const openvdb::Coord centre = v.data().grid->transform().worldToIndexNodeCentered(openvdb::Vec3d(1.0, 2.0, 3.0));
  CHECK(acc.getValue(centre) == Approx(1.0f).margin(1e-6));
  const openvdb::Coord outside =
      v.data().grid->transform().worldToIndexNodeCentered(openvdb::Vec3d(1.0 + kRadius + 1.0, 2.0, 3.0));
  CHECK(acc.getValue(outside) == Approx(0.0f).margin(1e-6));
  // The domain is the inside: about the sphere's diameter in voxels.
  CHECK(v.dims().x == Approx(2.0 * kRadius / kVoxel).margin(2.0));

  // A fog volume (the default class) is loaded as stored, without a note.
  openvdb::FloatGrid::Ptr fog = sphere->deepCopy();
  fog->setGridClass(openvdb::GRID_FOG_VOLUME);
  writeGrid(dir / "distances.vdb", fog);
  const nyqvol::Volume asStored = nyqvol::loadVolume(dir / "distances.vdb");
  CHECK(asStored.loadNote().empty());
  CHECK(asStored.maxValue() == Approx(kHalfWidth * kVoxel).margin(1e-5));
}

TEST_CASE("a level set with a non-positive background is refused naming the grid", "[vdb]") {
  nyqvol::initializeOpenVdb();
  const fs::path dir = freshFolder("vdb_grid_class", "bad-level-set");
  openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(-1.0f);
  grid->setName("bogus");
  grid->setGridClass(openvdb::GRID_LEVEL_SET);
  grid->tree().setValue(openvdb::Coord(0, 0, 0), -0.5f);
  writeGrid(dir / "bogus.vdb", grid);
  REQUIRE_THROWS_AS(nyqvol::loadVolume(dir / "bogus.vdb"), nyqvol::InputError);
  REQUIRE_THROWS_WITH(nyqvol::loadVolume(dir / "bogus.vdb"),
                      Contains("bogus.vdb") && Contains("'bogus'") && Contains("level set"));
}
