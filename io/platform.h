// speechface io: what differs between operating systems, declared once and implemented in one file
// each (platform_linux.cpp, platform_windows.cpp). Everything else in io and cli is portable C++.
// File names everywhere are UTF-8 strings; native_path() makes the path the OS opens (UTF-16 on Windows).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace speechface::io::platform {

// A UTF-8 file name as the OS's path (on Windows the wide name, so `Zoë's voice.wav` opens).
inline std::filesystem::path native_path(const std::string& utf8) {
  return std::filesystem::path(std::u8string(utf8.begin(), utf8.end()));
}
// libsndfile's sf_open for a UTF-8 name (sf_wchar_open on Windows): a SNDFILE*, or null.
void* open_sound_file(const std::string& utf8, int sfm_mode, void* sf_info);
// The command line's arguments as UTF-8 (on Windows from the UTF-16 command line, not the ANSI argv).
std::vector<std::string> utf8_arguments(int argc, char** argv);

// stderr sent nowhere while an audio library probes its host APIs (they print pages to it).
class QuietStderr {
 public:
  QuietStderr();
  ~QuietStderr();
  QuietStderr(const QuietStderr&) = delete;
  QuietStderr& operator=(const QuietStderr&) = delete;

 private:
  int saved_ = -1;
};
// The audio libraries' own messages (ALSA's) kept instead of printed; the last one explains a
// "no device" error: "; ALSA: <message>", or "".
void route_audio_library_messages();
std::string audio_library_hint();
// The running JACK server's period in frames (0 when none answers, and on Windows).
int jack_period_frames();
// What to do when a capture device cannot be opened, for this OS's audio stack.
std::string audio_setup_hint();

// handler(sig) on an interrupt or a termination request (SIGINT, SIGTERM; SIGHUP too where it exists;
// Windows' console Ctrl+C and Ctrl+Break). The handler must be async-signal-safe.
void on_interrupt(void (*handler)(int), bool include_hangup);
void restore_default_and_raise(int sig);  // from such a handler: end the process by sig
// A closed stdout or a file-size limit becomes a failed write, reported, not a death by signal.
void ignore_write_signals();
// stdin and stdout as bytes: CSV, JSONL and WAV pipes keep "\n" and every byte on Windows too.
void binary_stdio();
bool remove_file_signal_safe(const char* path);
int process_id();
std::filesystem::path executable_path();  // this program's file ("" if the OS does not say)
bool stderr_is_terminal();
// Offline commands' memory policy (glibc's heap tuned for their tens of MB; nothing elsewhere).
void offline_memory();
// A new, empty file of a unique name in the temporary folder, ending in suffix; its UTF-8 path.
std::string unique_temp_file(const std::string& stem, const std::string& suffix);

}  // namespace speechface::io::platform
