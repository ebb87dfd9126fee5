// speechface: the command-line tool. One file per subcommand (commands.h); this only dispatches.
#include <CLI/CLI.hpp>
#include <csignal>
#include <iostream>

#include "commands.h"
#include "io/temp_file.h"

int main(int argc, char** argv) {
  namespace cli = speechface::cli;
  CLI::App app{"speechface: speech-driven face point trajectories (Arslan & Talkin)"};
  app.require_subcommand(1);
  const cli::Subcommand commands[] = {cli::add_train(app), cli::add_synth(app),   cli::add_eval(app),
                                      cli::add_analyze(app), cli::add_similarity(app), cli::add_live(app),
                                      cli::add_demo(app),  cli::add_serve(app),   cli::add_latency(app)};
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  // A closed stdout or a file-size limit becomes a failed write (EPIPE, EFBIG) reported as an error,
  // not a silent death by signal; an interrupt removes any half-written temporary file (live
  // replaces this with its own graceful stop).
  std::signal(SIGPIPE, SIG_IGN);
  std::signal(SIGXFSZ, SIG_IGN);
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
