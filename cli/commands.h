// speechface CLI: the subcommands, one file each. add_<name> registers its flags (a struct the file
// owns) on the app and returns what to run once they are parsed; main() only dispatches.
#pragma once

#include "common.h"

namespace speechface::cli {

Subcommand add_train(CLI::App& app);       // train.cpp
Subcommand add_synth(CLI::App& app);       // synth.cpp
Subcommand add_eval(CLI::App& app);        // eval.cpp
Subcommand add_analyze(CLI::App& app);     // analyze.cpp
Subcommand add_similarity(CLI::App& app);  // analyze.cpp
Subcommand add_live(CLI::App& app);        // live.cpp
Subcommand add_demo(CLI::App& app);        // demo.cpp
Subcommand add_serve(CLI::App& app);       // serve.cpp
Subcommand add_cues(CLI::App& app);        // cues.cpp
Subcommand add_latency(CLI::App& app);     // latency.cpp

}  // namespace speechface::cli
