// speechface: the command-line tool. One file per subcommand (commands.h); this only dispatches.
#include <CLI/CLI.hpp>
#include <iostream>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"
#include "io/platform.h"
#include "io/temp_file.h"

int main(int argc, char** argv) {
  namespace cli = speechface::cli;
  CLI::App app{"speechface: speech-driven face point trajectories (Arslan & Talkin)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "speechface " SPEECHFACE_VERSION);
  const cli::Subcommand commands[] = {cli::add_train(app), cli::add_synth(app),   cli::add_eval(app),
                                      cli::add_analyze(app), cli::add_similarity(app), cli::add_live(app),
                                      cli::add_demo(app),  cli::add_serve(app),   cli::add_cues(app),
#ifndef _WIN32
                                      cli::add_latency(app)
#else  // a JACK loopback, which Windows lacks: the subcommand says so
                                      {app.add_subcommand("latency", "(Linux only) the latency measured through a JACK loopback")->allow_extras(),
                                       []() -> int {
                                         throw std::runtime_error(
                                             "latency measures through a JACK loopback, which the Windows build does not have: run it "
                                             "on Linux (docs/LATENCY.md)");
                                       }}
#endif
  };
  // UTF-8 arguments (file names), also on Windows, whose argv is the ANSI code page's.
  std::vector<std::string> args = speechface::io::platform::utf8_arguments(argc, argv);
  std::vector<char*> arg_ptrs;
  for (auto& a : args) arg_ptrs.push_back(a.data());
  try {
    app.parse(static_cast<int>(arg_ptrs.size()), arg_ptrs.data());
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  // A closed stdout or a file-size limit becomes a failed write (EPIPE, EFBIG) reported as an error,
  // not a silent death by signal; an interrupt removes any half-written temporary file (live
  // replaces this with its own graceful stop).
  speechface::io::platform::ignore_write_signals();
  speechface::io::platform::binary_stdio();
  speechface::io::install_temp_file_cleanup();
  try {
    for (const auto& c : commands)
      if (*c.app) return c.run();
  } catch (const std::exception& e) {
    std::cerr.clear();  // an audio library's thread cancelled mid-write may have set badbit (live.cpp)
    std::cerr << "speechface: error: " << e.what() << "\n";
    return 1;
  }
  return 1;
}
