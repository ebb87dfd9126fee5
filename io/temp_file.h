// speechface io: temporary files of atomic writes, removed if a signal ends the process.
//
// Every output is written to "<path>.tmp.<pid>" and renamed into place when complete. While such a
// file exists it is registered here; install_temp_file_cleanup() makes SIGINT, SIGTERM and SIGHUP
// remove the registered files (unlink only: async-signal-safe; on Windows the console's Ctrl+C) and then end the process by that
// signal, so an interrupted `train` or `synth` leaves neither the output nor a temporary behind.
#pragma once

#include <string>

namespace speechface::io {

std::string temp_path_for(const std::string& path);  // "<path>.tmp.<pid>"
void register_temp_file(const std::string& tmp);     // at most kMaxTempFiles at once (extra ones: not guarded)
void unregister_temp_file(const std::string& tmp);
void install_temp_file_cleanup();
inline constexpr int kMaxTempFiles = 64;

}  // namespace speechface::io
