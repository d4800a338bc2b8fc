/// @file cli_run.h
/// Shared helpers for tests that run the nyqvol program: run it with arguments, capture its exit
/// status and output, and check the bad-input contract (exit 2, one line naming the problem, no
/// output left behind).
#pragma once

#include "support/files.h"

#include <catch2/catch.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <sys/wait.h>

namespace nyqvol::test {

namespace fs = std::filesystem;

/// What one run of the program did: exit status (-1 when it died of a signal; then `signal` says which).
struct CliRun {
  int status = -1;
  int signal = 0;
  std::string out, err;
};

/// Runs `prefix 'nyqvol' args` through /bin/sh, capturing stdout and stderr in two hidden files in
/// `captureDir` that listFolder() leaves out. `prefix` may set limits, e.g. "ulimit -f 10;".
inline CliRun runCli(const std::string& args, const fs::path& captureDir, const std::string& prefix = "") {
  const fs::path out = captureDir / ".stdout.txt", err = captureDir / ".stderr.txt";
  const std::string cmd =
      prefix + " '" + std::string(NYQVOL_CLI_PATH) + "' " + args + " >'" + out.string() + "' 2>'" + err.string() + "'";
  const int raw = std::system(cmd.c_str());
  CliRun r;
  if (WIFEXITED(raw)) {
    r.status = WEXITSTATUS(raw);
    // The shell reports a child killed by signal N as 128 + N.
    if (r.status > 128 && r.status < 128 + 65) r.signal = r.status - 128;
  }
  r.out = slurp(out);
  r.err = slurp(err);
  fs::remove(out);
  fs::remove(err);
  return r;
}

inline std::size_t lineCount(const std::string& s) {
  std::size_t n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

/// A refused command: exit status 2 and one line on stderr that mentions `mention`.
inline void requireRefused(const CliRun& r, const std::string& mention) {
  INFO("status " << r.status << ", stderr: " << r.err);
  CHECK(r.status == 2);
  CHECK(lineCount(r.err) == 1);
  CHECK(r.err.find(mention) != std::string::npos);
}

}  // namespace nyqvol::test
