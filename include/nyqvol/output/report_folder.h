/// @file report_folder.h
/// Output folders that never destroy what the user did not ask to replace (docs/conventions.md,
/// "Files"): a report folder is created new, or replaces an empty folder, or, only when asked to
/// (overwrite), a folder that holds an earlier nyqvol report and nothing else.
#pragma once

#include <nyqvol/core/export.h>

#include <filesystem>
#include <string>

namespace nyqvol {

/// Name of the marker file a report folder holds: it lists every file and folder the report wrote.
inline constexpr const char* kReportMarkerName = ".nyqvol-report";

/// Checks that `dir` may receive a report: its parent exists; `dir` does not exist, or is an empty
/// folder, or (with overwrite) a folder whose every entry is listed in its marker file.
/// @throw InputError naming the folder and the problem (e.g. the first entry nyqvol did not write).
NYQVOL_API void checkReportFolder(const std::filesystem::path& dir, bool overwrite);

/// Called by ReportFolder::commit() after its last check and before it moves the report into place
/// (null: nothing). Tests use it to create a concurrent report inside that window.
using ReportMoveHook = void (*)(const std::filesystem::path& target);
NYQVOL_API void setReportMoveHook(ReportMoveHook hook);

/// A report folder being written. Files go into staging(), a hidden folder beside the target that
/// the temporary-file hooks know of (io.h), so an interrupted program removes it; commit() writes the
/// marker and puts the folder in place. Destroyed without commit(), the staging folder is removed.
/// @note Not thread safe; one writer per folder.
class NYQVOL_API ReportFolder {
 public:
  /// @throw InputError as checkReportFolder(), or when the staging folder cannot be made.
  ReportFolder(const std::filesystem::path& dir, bool overwrite);
  ~ReportFolder();
  ReportFolder(const ReportFolder&) = delete;
  ReportFolder& operator=(const ReportFolder&) = delete;

  /// The folder to write into.
  const std::filesystem::path& staging() const { return mStaging; }
  /// The target folder, absolute.
  const std::filesystem::path& target() const { return mTarget; }

  /// Writes the marker and moves staging() onto the target. An earlier report is first moved aside
  /// and then removed entry by entry (only what its marker lists), so an interruption never leaves
  /// the user without a report. @throw InputError naming the folder.
  void commit();

 private:
  std::filesystem::path mShown;  ///< as the user spelled it, for messages
  std::filesystem::path mTarget;
  std::filesystem::path mStaging;
  bool mOverwrite = false;
  bool mCommitted = false;
};

}  // namespace nyqvol
