// The shared libnyqvol: no plugin is built in; each is opened from its own file.
#include "plugins/plugin_loader.h"

namespace nyqvol::plugins {

const void* builtinPlugin(const std::string&) { return nullptr; }

}  // namespace nyqvol::plugins
