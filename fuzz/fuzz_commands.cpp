// Fuzz target: the command language (lib/runtime/command_language.cpp: parse_command and
// CommandInterpreter) driving a Simulator on a small model, as `gf-simulate --stream` does. The
// model is the first seed of fuzz/corpus/fuzz_h5_greens/ (dense) or of fuzz_h5_sparse/ (wavelet
// fast summation), chosen by the input's length; every input starts from a fresh simulator.
//
// Checked for every line: exactly one reply line (`displacements`: `ok N` and N lines), starting
// with `ok` or `error LINE: `, and no non-finite number in an `ok` reply (a refused command is
// fine, a garbage answer is not).
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz_common.h"
#include "gf/runtime/command_language.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/simulator.h"

namespace {

std::shared_ptr<const gf::GreensOperator> g_models[2];

std::string first_seed(const char* dir) {
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(gf::fuzz::corpus_file(dir)))
    if (e.path().extension() == ".h5") files.push_back(e.path().string());
  if (files.empty()) std::abort();
  std::sort(files.begin(), files.end());
  return files.front();
}

[[noreturn]] void bad_reply(const std::string& line, const std::string& reply, const char* why) {
  std::fprintf(stderr, "gf-fuzz: %s\n  command: %s\n  reply: %s\n", why, line.c_str(), reply.c_str());
  std::abort();
}

void check_reply(const std::string& line, std::int64_t number, const std::string& reply) {
  if (reply.empty() || reply.back() != '\n') bad_reply(line, reply, "reply is not one terminated line");
  const std::size_t first_end = reply.find('\n');
  const std::string head = reply.substr(0, first_end);
  const std::string error_prefix = "error " + std::to_string(number) + ": ";
  if (head.rfind(error_prefix, 0) == 0) {
    if (first_end + 1 != reply.size()) bad_reply(line, reply, "an error reply spans several lines");
    return;
  }
  if (head != "ok" && head.rfind("ok ", 0) != 0)
    bad_reply(line, reply, "reply starts with neither 'ok' nor 'error LINE: '");
  std::size_t lines = 0;
  for (char c : reply) lines += c == '\n';
  std::size_t expected = 1;
  {
    gf::Command c;
    if (gf::parse_command(line, c) && c.kind == gf::Command::Kind::displacements)
      expected = 1 + std::strtoull(head.c_str() + 3, nullptr, 10);
  }
  if (lines != expected) bad_reply(line, reply, "wrong number of reply lines");
  if (reply.find("nan") != std::string::npos || reply.find("inf") != std::string::npos) {
    gf::Command c;
    if (!(gf::parse_command(line, c) && c.kind == gf::Command::Kind::help))
      bad_reply(line, reply, "a non-finite number in an ok reply");
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  gf::fuzz::quiet_single_threaded();
  g_models[0] = gf::load_greens_operator(first_seed("fuzz_h5_greens"));
  g_models[1] = gf::load_greens_operator(first_seed("fuzz_h5_sparse"));
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  gf::SimulatorOptions options;
  options.max_contact_iterations = 8;
  gf::Simulator sim(g_models[size % 2], options);
  gf::CommandInterpreter interp(sim);
  std::size_t start = 0;
  std::int64_t number = 0;
  while (start < text.size() && number < 256) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    const std::string line(text.substr(start, end - start));
    start = end + 1;
    ++number;
    std::string reply;
    bool go_on = true;
    try {
      go_on = interp.execute_line(line, number, reply);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "gf-fuzz: execute_line threw: %s\n", e.what());
      std::abort();
    }
    gf::Command c;
    bool command = false;
    try {
      command = gf::parse_command(line, c);
    } catch (const gf::Error&) {
      command = true;  // a malformed command still gets its error reply
    }
    if (!command) {
      if (!reply.empty()) bad_reply(line, reply, "a blank or comment line got a reply");
    } else {
      check_reply(line, number, reply);
    }
    if (!go_on) break;
  }
  return 0;
}
