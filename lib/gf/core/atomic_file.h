// Atomic outputs: a tool writes its output under a temporary name in the destination's folder and
// renames it into place only when complete, so an interrupted run (error, SIGINT, SIGTERM, full
// disk) never leaves a partial or corrupt target behind. "-" means standard output.
#pragma once
#include <string>
#include <string_view>

namespace gf {

// A temporary path beside `target`, removed on destruction or on SIGINT/SIGTERM/SIGHUP unless
// commit() renamed it onto `target`.
class TempOutput {
 public:
  explicit TempOutput(std::string target);
  ~TempOutput();
  TempOutput(const TempOutput&) = delete;
  TempOutput& operator=(const TempOutput&) = delete;

  const std::string& temp_path() const { return temp_; }
  const std::string& target() const { return target_; }
  // fsync the temporary file and rename it onto the target. Throws gf::Error naming the target.
  void commit();
  // Remove the temporary file now (idempotent).
  void discard();

 private:
  std::string target_;
  std::string temp_;
  int slot_ = -1;
  bool done_ = false;
};

// A committed output whose set is not complete yet (a frames file before its XDMF sidecar, a
// mesh file before its --export-mesh): removed on destruction (an error unwinding) and on
// SIGINT/SIGTERM/SIGHUP until keep(), so that a set of outputs appears whole or not at all.
class PendingOutput {
 public:
  explicit PendingOutput(std::string path);
  ~PendingOutput();
  PendingOutput(const PendingOutput&) = delete;
  PendingOutput& operator=(const PendingOutput&) = delete;
  void keep();  // the set is complete: leave the file in place

 private:
  std::string path_;
  int slot_ = -1;
  bool kept_ = false;
};

// Writes `bytes` to `path` atomically, or to stdout when path is "-".
void write_file_atomic(const std::string& path, std::string_view bytes);

// Reads a whole file, or stdin when path is "-". Throws gf::Error naming the file.
std::string read_file_bytes(const std::string& path);

// Writes bytes to stdout, checking for errors (a closed pipe, a full disk).
void write_stdout(std::string_view bytes);

}  // namespace gf
