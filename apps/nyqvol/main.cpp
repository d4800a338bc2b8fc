// nyqvol: the command-line renderer. Parsing, printing and exit codes only; the work is the library's.
// Exit status: 0 success, 2 usage or input error (one line on stderr), 1 internal failure.
// Each command is in its own file: render_command, compare_command, info_command, spectrum_command.
#include "cli_common.h"
#include "compare_command.h"
#include "distributed.h"
#include "info_command.h"
#include "render_command.h"
#include "signals.h"
#include "spectrum_command.h"
#include "view_command.h"

#include <nyqvol/core/file_identity.h>
#include <nyqvol/core/io.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/version.h>

#include <CLI/CLI.hpp>

#include <cstdio>
#include <string>

using namespace nyqvol;
using namespace nyqvol::app;

namespace {

/// Runs the parsed subcommand; `command` names it for the error line.
int runParsed(const CLI::App& app, const RenderArgs& render, const CompareArgs& compare, const InfoArgs& info, int argc,
              char** argv, const char*& command) {
  if (app.got_subcommand("render")) {
    command = "nyqvol render";
    return runRender(render);
  }
  if (app.got_subcommand("compare")) {
    command = "nyqvol compare";
    std::string commandLine = "nyqvol";
    for (int i = 1; i < argc; ++i) commandLine += std::string(" ") + argv[i];
    return runCompare(compare, commandLine);
  }
  if (app.got_subcommand("spectrum")) {
    command = "nyqvol spectrum";
    return runSpectrumCommand();
  }
  if (app.got_subcommand("info")) {
    command = "nyqvol info";
    return runInfo(info);
  }
  return kExitInternal;
}

/// Prints a command's error and returns its exit status; under mpirun, ends every rank with it
/// (a rank that fails must not leave the others waiting in the exchange).
int fail(const char* command, const std::string& what, int status) {
  const Ranks r = ranks();
  if (r.size > 1) {
    std::fprintf(stderr, "%s (rank %d of %d): %s\n", command, r.rank, r.size, what.c_str());
    abortRanks(status);
  }
  std::fprintf(stderr, "%s: %s\n", command, what.c_str());
  return status;
}

}  // namespace

int main(int argc, char** argv) {
  nyqvol::app::initRanks(argc, argv);  // MPI, when started by mpirun (distributed.h)
  struct Finalize {
    ~Finalize() { nyqvol::app::finalizeRanks(); }
  } finalize;
  // SIGINT/SIGTERM/SIGHUP remove unfinished temporary outputs and exit 130/143/129; SIGXFSZ is ignored.
  nyqvol::app::installInterruptHandlers();
  nyqvol::setTemporaryFileHooks(&nyqvol::app::registerTemporary, &nyqvol::app::unregisterTemporary);
  CLI::App app{"nyqvol " NYQVOL_VERSION
               ": a volume ray caster that samples as densely as the data and "
               "the transfer function need (Bergner et al. 2006)",
               "nyqvol"};
  // The version, and the ray-packet kernels this CPU runs (--simd auto takes the first).
  std::string kernels;
  for (const std::string& k : simdKernels()) kernels += (kernels.empty() ? "" : " ") + k;
  app.set_version_flag("--version", std::string("nyqvol " NYQVOL_VERSION "\nray packets (--simd): ") +
                                        (kernels.empty() ? "none (scalar loop only)" : kernels));
  app.require_subcommand(1);

  RenderArgs render;
  addRenderCommand(app, render);
  CompareArgs compare;
  addCompareCommand(app, compare);
  InfoArgs info;
  addInfoCommand(app, info);
  nyqvol::app::addSpectrumCommand(app);
  ViewArgs view;
  addViewCommand(app, view);

  const char* command = "nyqvol";
  try {
    app.parse(argc, argv);
    if (app.got_subcommand("view")) {
      command = "nyqvol view";
      return runView(view);
    }
    return runParsed(app, render, compare, info, argc, argv, command);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    return fail(command, std::string(e.what()) + " (see --help)", kExitInput);
  } catch (const InputError& e) {
    return fail(command, e.what(), kExitInput);
  } catch (const std::invalid_argument& e) {
    return fail(command, e.what(), kExitInput);
  } catch (const std::exception& e) {
    return fail(command, std::string("internal error: ") + e.what(), kExitInternal);
  }
  return kExitInternal;
}
