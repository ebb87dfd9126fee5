#include "temp_file.h"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cstring>

namespace speechface::io {
namespace {
constexpr size_t kMaxPath = 4096;
char g_paths[kMaxTempFiles][kMaxPath];
std::atomic<bool> g_used[kMaxTempFiles];     // slot holds a path the signal handler removes
std::atomic<bool> g_claimed[kMaxTempFiles];  // slot taken by a thread (batch synth registers from many)

void on_fatal_signal(int sig) {
  for (int i = 0; i < kMaxTempFiles; ++i)
    if (g_used[i].load()) ::unlink(g_paths[i]);
  signal(sig, SIG_DFL);
  raise(sig);
}
}  // namespace

std::string temp_path_for(const std::string& path) { return path + ".tmp." + std::to_string(getpid()); }

void register_temp_file(const std::string& tmp) {
  if (tmp.size() >= kMaxPath) return;
  for (int i = 0; i < kMaxTempFiles; ++i) {
    bool free_slot = false;
    if (!g_claimed[i].compare_exchange_strong(free_slot, true)) continue;
    std::memcpy(g_paths[i], tmp.c_str(), tmp.size() + 1);
    g_used[i].store(true);
    return;
  }
}

void unregister_temp_file(const std::string& tmp) {
  for (int i = 0; i < kMaxTempFiles; ++i)
    if (g_used[i].load() && tmp == g_paths[i]) {
      g_used[i].store(false);
      g_claimed[i].store(false);
      return;
    }
}

void install_temp_file_cleanup() {
  struct sigaction sa {};
  sa.sa_handler = on_fatal_signal;
  sigemptyset(&sa.sa_mask);
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) sigaction(sig, &sa, nullptr);
}

}  // namespace speechface::io
