#include "temp_file.h"

#include <atomic>
#include <cstring>

#include "platform.h"

namespace speechface::io {
namespace {
constexpr size_t kMaxPath = 4096;
char g_paths[kMaxTempFiles][kMaxPath];
std::atomic<bool> g_used[kMaxTempFiles];     // slot holds a path the signal handler removes
std::atomic<bool> g_claimed[kMaxTempFiles];  // slot taken by a thread (batch synth registers from many)

void on_fatal_signal(int sig) {
  for (int i = 0; i < kMaxTempFiles; ++i)
    if (g_used[i].load()) platform::remove_file_signal_safe(g_paths[i]);
  platform::restore_default_and_raise(sig);
}
}  // namespace

std::string temp_path_for(const std::string& path) { return path + ".tmp." + std::to_string(platform::process_id()); }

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
  platform::on_interrupt(&on_fatal_signal, true);
}

}  // namespace speechface::io
