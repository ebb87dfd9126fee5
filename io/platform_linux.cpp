// Linux's side of io/platform.h: ALSA's and JACK's libraries, POSIX signals, glibc's heap.
#include "platform.h"

#include <alsa/asoundlib.h>
#include <fcntl.h>
#include <jack/jack.h>
#include <malloc.h>
#include <sndfile.h>
#include <signal.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <stdexcept>

namespace speechface::io::platform {

void* open_sound_file(const std::string& utf8, int sfm_mode, void* sf_info) {
  return sf_open(utf8.c_str(), sfm_mode, static_cast<SF_INFO*>(sf_info));
}

std::vector<std::string> utf8_arguments(int argc, char** argv) { return {argv, argv + argc}; }

QuietStderr::QuietStderr() {
  fflush(stderr);
  saved_ = dup(2);
  const int devnull = ::open("/dev/null", O_WRONLY);
  if (devnull >= 0) {
    dup2(devnull, 2);
    ::close(devnull);
  }
}
QuietStderr::~QuietStderr() {
  fflush(stderr);
  if (saved_ >= 0) {
    dup2(saved_, 2);
    ::close(saved_);
  }
}

namespace {
// ALSA's library messages (pages of "ALSA lib confmisc.c..." on a machine without a sound card).
char g_alsa_last[256] = "";
void alsa_message(const char*, int, const char*, int, const char* fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(g_alsa_last, sizeof g_alsa_last, fmt, ap);
  va_end(ap);
}
}  // namespace

void route_audio_library_messages() {
  static std::once_flag once;
  std::call_once(once, [] { snd_lib_error_set_handler(&alsa_message); });
}
std::string audio_library_hint() { return g_alsa_last[0] ? std::string("; ALSA: ") + g_alsa_last : std::string(); }
std::string audio_setup_hint() { return "start a JACK or PulseAudio server, or check the ALSA device (--list-devices)"; }

int jack_period_frames() {
  jack_status_t status;
  jack_client_t* c = jack_client_open("speechface-period", JackNoStartServer, &status);
  if (!c) return 0;
  const int n = static_cast<int>(jack_get_buffer_size(c));
  jack_client_close(c);
  return n;
}

void on_interrupt(void (*handler)(int), bool include_hangup) {
  struct sigaction sa {};
  sa.sa_handler = handler;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  if (include_hangup) sigaction(SIGHUP, &sa, nullptr);
}
void restore_default_and_raise(int sig) {
  signal(sig, SIG_DFL);
  raise(sig);
}
void ignore_write_signals() {
  signal(SIGPIPE, SIG_IGN);
  signal(SIGXFSZ, SIG_IGN);
}
void binary_stdio() {}  // POSIX streams are bytes already
bool remove_file_signal_safe(const char* path) { return ::unlink(path) == 0; }
std::filesystem::path executable_path() {
  std::error_code ec;
  auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::filesystem::path() : p;
}
int process_id() { return static_cast<int>(getpid()); }
bool stderr_is_terminal() { return isatty(2) != 0; }

// Offline commands' buffers (features, PCs, points, CSV) are tens of MB, made once and written once.
// glibc gives each block of 128 KiB and more a fresh mmap, which the kernel then faults in 4 KiB at a
// time, and on a VM faults are dear (bench/RESULTS.md section 10). Instead, blocks up to 32 MiB come
// from the heap, which grows 64 MiB at a time, kept, and asked for transparent huge pages (a fault per
// 2 MiB where the system allows them: THP "madvise" or "always"; nothing changes where it does not).
// Only when the heap is glibc's: under a sanitizer's allocator, nothing is done.
void offline_memory() {
  mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc's largest
  mallopt(M_TOP_PAD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
  const auto before = reinterpret_cast<uintptr_t>(sbrk(0));
  void* block = malloc(16 << 20);  // grows the heap now, by this and the top pad (neither touched)
  const auto after = reinterpret_cast<uintptr_t>(sbrk(0)), at = reinterpret_cast<uintptr_t>(block);
  const uintptr_t huge = 2u << 20;
  const uintptr_t lo = (at + huge - 1) & ~(huge - 1), hi = after & ~(huge - 1);
  if (block && after >= before + (16u << 20) && at < after && at + (16u << 20) <= after && hi > lo)
    madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);  // a hint: a refusal changes nothing
  free(block);
}

std::string unique_temp_file(const std::string& stem, const std::string& suffix) {
  const char* dir = std::getenv("TMPDIR");
  std::string tmpl = std::string(dir && *dir ? dir : "/tmp") + "/" + stem + "-XXXXXX" + suffix;
  const int fd = mkstemps(tmpl.data(), static_cast<int>(suffix.size()));
  if (fd < 0) throw std::runtime_error("cannot make a temporary file " + tmpl);
  ::close(fd);
  return tmpl;
}

}  // namespace speechface::io::platform
