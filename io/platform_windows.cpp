// Windows' side of io/platform.h: UTF-16 command lines and paths, the console's Ctrl+C, no ALSA/JACK.
#include "platform.h"

#include <windows.h>
#define ENABLE_SNDFILE_WINDOWS_PROTOTYPES 1
#include <sndfile.h>
#include <fcntl.h>
#include <io.h>
#include <shellapi.h>

#include <atomic>
#include <csignal>
#include <iterator>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>

namespace speechface::io::platform {

namespace {
std::string to_utf8(const wchar_t* w) {
  const int n = WideCharToMultiByte(CP_UTF8, 0, w, -1, nullptr, 0, nullptr, nullptr);
  if (n <= 0) return {};
  std::string s(static_cast<size_t>(n), '\0');
  WideCharToMultiByte(CP_UTF8, 0, w, -1, s.data(), n, nullptr, nullptr);
  s.pop_back();  // the terminating NUL
  return s;
}
}  // namespace

void* open_sound_file(const std::string& utf8, int sfm_mode, void* sf_info) {
  return sf_wchar_open(native_path(utf8).c_str(), sfm_mode, static_cast<SF_INFO*>(sf_info));
}

// main's argv is the ANSI code page's (`Zoë` arrives as `Zo?`): take the UTF-16 command line instead.
std::vector<std::string> utf8_arguments(int argc, char** argv) {
  int n = 0;
  wchar_t** w = CommandLineToArgvW(GetCommandLineW(), &n);
  if (!w || n != argc) {
    if (w) LocalFree(w);
    return {argv, argv + argc};
  }
  std::vector<std::string> out;
  for (int i = 0; i < n; ++i) out.push_back(to_utf8(w[i]));
  LocalFree(w);
  return out;
}

QuietStderr::QuietStderr() {
  fflush(stderr);
  saved_ = _dup(2);
  const int nul = _open("NUL", _O_WRONLY);
  if (nul >= 0) {
    _dup2(nul, 2);
    _close(nul);
  }
}
QuietStderr::~QuietStderr() {
  fflush(stderr);
  if (saved_ >= 0) {
    _dup2(saved_, 2);
    _close(saved_);
  }
}

void route_audio_library_messages() {}
std::string audio_library_hint() { return {}; }
std::string audio_setup_hint() {
  return "check Windows' Sound settings (a recording device enabled) and Privacy & security > Microphone "
         "(access allowed for desktop apps), or name a device: --list-devices";
}
int jack_period_frames() { return 0; }

namespace {
std::atomic<void (*)(int)> g_handler{nullptr};
// The console runs this on a thread of its own: Ctrl+C is SIGINT, Ctrl+Break, closing the window,
// logging off and shutting down are SIGTERM.
BOOL WINAPI console_event(DWORD event) {
  auto* h = g_handler.load();
  if (!h) return FALSE;
  h(event == CTRL_C_EVENT ? SIGINT : SIGTERM);
  return TRUE;
}
}  // namespace

void on_interrupt(void (*handler)(int), bool) {
  g_handler.store(handler);
  SetConsoleCtrlHandler(&console_event, TRUE);
}
void restore_default_and_raise(int sig) { std::_Exit(128 + sig); }  // as a shell reports a death by sig
void ignore_write_signals() {}  // no SIGPIPE or SIGXFSZ: a failed write is an error return already
void binary_stdio() {
  _setmode(_fileno(stdin), _O_BINARY);
  _setmode(_fileno(stdout), _O_BINARY);
}
bool remove_file_signal_safe(const char* path) {
  wchar_t w[MAX_PATH * 4];
  if (MultiByteToWideChar(CP_UTF8, 0, path, -1, w, static_cast<int>(std::size(w))) <= 0) return false;
  return DeleteFileW(w) != 0;
}
std::filesystem::path executable_path() {
  wchar_t w[32768];
  const DWORD n = GetModuleFileNameW(nullptr, w, static_cast<DWORD>(std::size(w)));
  return n > 0 && n < std::size(w) ? std::filesystem::path(std::wstring(w, n)) : std::filesystem::path();
}
int process_id() { return static_cast<int>(GetCurrentProcessId()); }
bool stderr_is_terminal() { return _isatty(_fileno(stderr)) != 0; }
void offline_memory() {}  // the glibc heap tuning of platform_linux.cpp has no counterpart here

std::string unique_temp_file(const std::string& stem, const std::string& suffix) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path();
  for (unsigned attempt = 0; attempt < 100; ++attempt) {
    const std::string name = stem + "-" + std::to_string(GetCurrentProcessId()) + "-" +
                             std::to_string(GetTickCount64() % 1000000) + "-" + std::to_string(attempt) + suffix;
    const std::filesystem::path p = dir / native_path(name);
    HANDLE h = CreateFileW(p.c_str(), GENERIC_WRITE, 0, nullptr, CREATE_NEW, FILE_ATTRIBUTE_NORMAL, nullptr);
    if (h != INVALID_HANDLE_VALUE) {
      CloseHandle(h);
      const std::u8string u = p.u8string();
      return std::string(u.begin(), u.end());
    }
    if (GetLastError() != ERROR_FILE_EXISTS) break;
  }
  throw std::runtime_error("cannot make a temporary file in " + dir.string());
}

}  // namespace speechface::io::platform
