// Through a real audio server: JACK's dummy backend (headless, paced) at 16 kHz, and at 44.1 and
// 48 kHz, the rates of real microphones. A small JACK client plays a real utterance into a port;
// `speechface live` captures it with PortAudio and with RtAudio; the frames must equal offline
// `synth --smoother causal-triangular` of the 16 kHz audio the pipeline analysed (--record), and that
// audio must equal the played file up to the start offset (at 16 kHz exactly; through the stream
// resampler, at r >= 0.99: a fractional start phase). The decimator's start-up delay is skipped (output
// sample k is the input at k / 16 kHz), so the recorded audio starts with the captured audio, not with
// zeros: its delay (1.6 ms at 44.1 and 48 kHz) shows only as latency, which the budget counts.
// `speechface latency` runs here too: at 48 kHz, bursts through its own dummy server.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <limits>
#include <sstream>
#include <thread>

#include "../functional/common.h"
#include "io/files.h"

using namespace speechface;

namespace {
const std::string kModel = std::string(SPEECHFACE_SOURCE_DIR) + "/models/builtin/stem-pooled.sfm";

pid_t spawn(const std::vector<std::string>& args, const std::string& log) {
  const pid_t pid = fork();
  if (pid == 0) {
    FILE* f = std::fopen(log.c_str(), "w");
    if (f) {
      dup2(fileno(f), 1);
      dup2(fileno(f), 2);
    }
    std::vector<char*> argv;
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execvp(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

int wait_exit(pid_t pid, double timeout_s) {
  const auto t0 = std::chrono::steady_clock::now();
  int status = 0;
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < timeout_s) {
    if (waitpid(pid, &status, WNOHANG) == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  return -1;  // hung
}

std::string slurp(const std::string& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class Jack : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    server_ = "sftest" + std::to_string(getpid());
    setenv("JACK_DEFAULT_SERVER", server_.c_str(), 1);
    setenv("JACK_NO_AUDIO_RESERVATION", "1", 1);
    start_server();
  }
  static void TearDownTestSuite() { stop_server(); }
  void TearDown() override {
    if (rate_hz_ != 16000) {  // a rate test moved the server: back to 16 kHz for the next test
      stop_server();
      start_server();
    }
  }

  static void start_server(int rate_hz = 16000) {
    rate_hz_ = rate_hz;
    jackd_ = spawn({"jackd", "-n", server_, "--no-realtime", "-d", "dummy", "-r", std::to_string(rate_hz), "-p", "256"},
                   ::testing::TempDir() + "/jackd.log");
    for (int i = 0; i < 100; ++i) {  // poll jack_lsp until the server answers (10 s)
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      if (std::system(("jack_lsp -s " + server_ + " >/dev/null 2>&1").c_str()) == 0) {
        up_ = true;
        return;
      }
    }
    up_ = false;
  }
  static void stop_server() {
    if (jackd_ > 0) {
      kill(jackd_, SIGTERM);
      wait_exit(jackd_, 10);
      jackd_ = -1;
    }
    up_ = false;
  }
  void SetUp() override {
    if (!up_) SKIP_OR_FAIL("jackd (dummy backend) could not start; see " << ::testing::TempDir() << "/jackd.log");
    if (!io::file_exists(data_dir() + "/stem-e2va/audio/CXYFNE10.wav")) SKIP_OR_FAIL("no shared data at " << data_dir());
  }

  // rate_hz: the server's rate (the utterance is resampled to it with sox for the player).
  void capture_and_compare(const std::string& backend, int rate_hz = 16000) {
    if (rate_hz != 16000) {
      stop_server();
      start_server(rate_hz);
      ASSERT_TRUE(up_) << "jackd at " << rate_hz << " Hz; see " << ::testing::TempDir() << "/jackd.log";
    }
    const std::string wav16 = data_dir() + "/stem-e2va/audio/CXYFNE10.wav";
    const std::string dir = ::testing::TempDir() + "/" + backend + std::to_string(rate_hz);
    std::system(("mkdir -p " + dir).c_str());
    std::string wav = wav16;
    if (rate_hz != 16000) {
      wav = dir + "/played.wav";
      ASSERT_EQ(std::system(("sox '" + wav16 + "' -b 32 -e floating-point -r " + std::to_string(rate_hz) + " '" + wav + "' 2>/dev/null").c_str()), 0)
          << "sox (scripts/ci/setup.sh)";
    }
    const std::string client = "sfplay_" + backend;
    const std::string live_csv = dir + "/live.csv", rec = dir + "/rec.wav", off_csv = dir + "/off.csv";
    // The capture, and again (twice at most) only when the analysed audio is not the utterance and the
    // server reported xruns while the player ran: a --no-realtime client on a loaded machine misses
    // periods, which is not the engine's loss (its own drop counters are checked every time).
    for (int attempt = 1;; ++attempt) {
      const pid_t player = spawn({JACK_PLAYER, wav, client, "0.3"}, dir + "/player.log");
      bool registered = false;
      for (int i = 0; i < 100 && !registered; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        registered = std::system(("jack_lsp -s " + server_ + " | grep -q " + client + ":out").c_str()) == 0;
      }
      ASSERT_TRUE(registered) << slurp(dir + "/player.log");
      const pid_t live = spawn({SPEECHFACE_CLI, "live", "--model", kModel, "--backend", backend, "--device", client,
                                "--duration", "5.5", "--out", live_csv, "--record", rec},
                               dir + "/live.log");
      const int rc = wait_exit(live, 30);
      ASSERT_EQ(rc, 0) << slurp(dir + "/live.log");
      EXPECT_EQ(wait_exit(player, 10), 0) << slurp(dir + "/player.log");
      const std::string log = slurp(dir + "/live.log"), player_log = slurp(dir + "/player.log");
      EXPECT_NE(log.find("latency budget"), std::string::npos) << log;
      EXPECT_NE(log.find("at " + std::to_string(rate_hz) + " Hz"), std::string::npos) << log;
      if (rate_hz != 16000) EXPECT_NE(log.find("+ resampler 1.6 ms"), std::string::npos) << "the resampler's delay is in the budget\n" << log;
      EXPECT_NE(log.find("drops: audio queue 0 blocks, frame queue 0 frames"), std::string::npos) << log;
      EXPECT_NE(log.find(backend == "portaudio" ? "capture stamps adc" : "capture stamps callback"), std::string::npos) << log;
      const auto xruns_at = player_log.find(" xruns");
      const auto count_at = player_log.rfind(", ", xruns_at);
      ASSERT_NE(xruns_at, std::string::npos) << "the player's last line counts xruns\n" << player_log;
      const int xruns = std::atoi(player_log.c_str() + count_at + 2);

      // The analysed audio is the played file, shifted by the start offset.
      const auto played = io::read_audio(wav16, 16000), got = io::read_audio(rec, 16000);
      auto first_loud = [](const std::vector<float>& x) {
        for (size_t i = 0; i < x.size(); ++i)
          if (std::fabs(x[i]) > 0.01f) return static_cast<long>(i);
        return -1L;
      };
      ASSERT_GE(first_loud(got), 0) << "nothing captured";
      long offset = first_loud(got) - first_loud(played);
      double best = -2;
      if (rate_hz != 16000) {  // the best whole-sample lag near the first loud sample (the start is fractional at 16 kHz)
        const long guess = offset;
        for (long lag = guess - 8; lag <= guess + 8; ++lag) {
          if (lag < 0) continue;
          double sxy = 0, sxx = 0, syy = 0;
          for (size_t i = 0; i < played.size() && i + lag < got.size(); ++i) {
            sxy += static_cast<double>(played[i]) * got[i + lag];
            sxx += static_cast<double>(played[i]) * played[i];
            syy += static_cast<double>(got[i + lag]) * got[i + lag];
          }
          const double r = sxy / std::sqrt(sxx * syy + 1e-30);
          if (r > best) best = r, offset = lag;
        }
      }
      const bool complete = offset >= 0 && got.size() >= played.size() + offset;
      double max_err = std::numeric_limits<double>::infinity();
      if (rate_hz == 16000 && complete) {
        max_err = 0;
        for (size_t i = 0; i < played.size(); ++i) max_err = std::max(max_err, static_cast<double>(std::fabs(got[i + offset] - played[i])));
      }
      const bool same_audio = complete && (rate_hz == 16000 ? max_err < 1e-4 : best > 0.99);
      if (!same_audio && xruns > 0 && attempt < 3) {
        std::cerr << "[ RETRY    ] " << backend << " at " << rate_hz << " Hz: the analysed audio is not the utterance (r " << best
                  << ", max error " << max_err << ") and JACK reported " << xruns << " xruns while the player ran; capturing again\n";
        continue;
      }
      if (rate_hz != 16000) {
        // Resampled twice (sox up, the stream resampler down) and started at a fraction of a 16 kHz
        // sample (the device's start phase), so not exact; a missing block or a wrong rate falls far below.
        EXPECT_GT(best, 0.99) << rate_hz << " Hz: the analysed audio should be the utterance (" << xruns << " xruns reported, attempt " << attempt << ")";
      }
      ASSERT_GE(offset, 0);
      ASSERT_GE(got.size(), played.size() + offset) << "capture ended before the utterance did";
      if (rate_hz == 16000) EXPECT_LT(max_err, 1e-4) << "offset " << offset << " (" << xruns << " xruns reported, attempt " << attempt << ")";
      break;
    }

    // The live frames equal offline synthesis (causal triangle) of the same audio.
    const pid_t synth = spawn({SPEECHFACE_CLI, "synth", "--model", kModel, "--audio", rec, "--smoother", "causal-triangular", "--energy-ref", "live",
                               "--out", off_csv, "--controls-out", off_csv + ".controls"},
                              dir + "/synth.log");
    ASSERT_EQ(wait_exit(synth, 60), 0) << slurp(dir + "/synth.log");
    const std::string a = slurp(live_csv), b = join_csv_columns(slurp(off_csv), slurp(off_csv + ".controls"));
    EXPECT_GT(std::count(a.begin(), a.end(), '\n'), 300);
    EXPECT_EQ(a, b) << backend << " at " << rate_hz << " Hz: live and offline CSVs (points, PCs, controls) differ";
  }

  static inline std::string server_;
  static inline pid_t jackd_ = -1;
  static inline bool up_ = false;
  static inline int rate_hz_ = 16000;
};

TEST_F(Jack, PortAudioCaptureEqualsOfflineSynthesis) { capture_and_compare("portaudio"); }

TEST_F(Jack, RtAudioCaptureEqualsOfflineSynthesis) { capture_and_compare("rtaudio"); }

TEST_F(Jack, PortAudioAt44100HzEqualsOfflineOfAnalysedAudio) { capture_and_compare("portaudio", 44100); }
TEST_F(Jack, RtAudioAt44100HzEqualsOfflineOfAnalysedAudio) { capture_and_compare("rtaudio", 44100); }
TEST_F(Jack, PortAudioAt48kHzEqualsOfflineOfAnalysedAudio) { capture_and_compare("portaudio", 48000); }
TEST_F(Jack, RtAudioAt48kHzEqualsOfflineOfAnalysedAudio) { capture_and_compare("rtaudio", 48000); }

// `speechface latency` from outside: 20 bursts through its own JACK dummy server at 48 kHz. Every
// burst is found; the measured latency sits near the budget (a wrong clock mapping, a missed period
// or a broken detection moves it by tens of milliseconds or more); the JSON carries the documented keys.
TEST_F(Jack, LatencyCommandMeasuresBurstsAt48kHz) {
  for (const std::string backend : {"portaudio", "rtaudio"}) {
    const std::string dir = ::testing::TempDir() + "/latency-" + backend;
    std::system(("mkdir -p " + dir).c_str());
    const pid_t p = spawn({SPEECHFACE_CLI, "latency", "--jack-dummy", "--rate", "48000", "--backend", backend, "--bursts", "20",
                           "--json", "--svg", dir + "/hist.svg"},
                          dir + "/latency.log");
    ASSERT_EQ(wait_exit(p, 90), 0) << slurp(dir + "/latency.log");
    const std::string out = slurp(dir + "/latency.log");
    const auto num = [&](const std::string& key) {
      const auto at = out.find("\"" + key + "\":");
      return at == std::string::npos ? std::nan("") : std::atof(out.c_str() + at + key.size() + 3);
    };
    EXPECT_EQ(num("bursts"), 20) << out;
    EXPECT_EQ(num("detected"), 20) << out;
    const double budget = num("budget_ms"), p50 = num("p50_ms"), p99 = num("p99_ms"), mx = num("max_ms");
    EXPECT_GT(budget, 40) << out;
    EXPECT_LT(budget, 75) << out;
    EXPECT_GT(p50, budget - 12) << out;  // one 5.3 ms period either way, plus scheduling
    EXPECT_LT(p50, budget + 12) << out;
    EXPECT_LE(p50, p99);
    EXPECT_LE(p99, mx);
    EXPECT_NE(out.find(backend == "portaudio" ? "\"capture_stamps\":\"adc\"" : "\"capture_stamps\":\"callback\""), std::string::npos) << out;
    EXPECT_NE(slurp(dir + "/hist.svg").find("<svg"), std::string::npos);
  }
  // Against a running server at another rate: a clear error naming both rates.
  const pid_t bad = spawn({SPEECHFACE_CLI, "latency", "--rate", "48000", "--bursts", "2"}, ::testing::TempDir() + "/latency-bad.log");
  EXPECT_EQ(wait_exit(bad, 30), 1);
  const std::string log = slurp(::testing::TempDir() + "/latency-bad.log");
  EXPECT_NE(log.find("16000 Hz, not --rate 48000"), std::string::npos) << log;
}

// serve --mic: the server's own microphone (a JACK client playing a real utterance) reaches two
// browser-style viewers at WS /frames?source=mic (a Python websockets client each), both getting the
// same speech frames.
TEST_F(Jack, ServeMicFeedsFrameViewers) {
  const std::string dir = ::testing::TempDir() + "/servemic";
  std::system(("mkdir -p " + dir).c_str());
  const pid_t player = spawn({JACK_PLAYER, data_dir() + "/stem-e2va/audio/CXYFNE10.wav", "sfmic", "1.0"}, dir + "/player.log");
  bool registered = false;
  for (int i = 0; i < 100 && !registered; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    registered = std::system(("jack_lsp -s " + server_ + " | grep -q sfmic:out").c_str()) == 0;
  }
  ASSERT_TRUE(registered) << slurp(dir + "/player.log");
  const int port = 30000 + getpid() % 20000;
  const pid_t serve = spawn({SPEECHFACE_CLI, "serve", "--listen", "127.0.0.1:" + std::to_string(port), "--mic", "--backend", "portaudio",
                             "--device", "sfmic"},
                            dir + "/serve.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(700));
  const std::string client = std::string(SPEECHFACE_SOURCE_DIR) + "/tests/serve/frames_viewer.py";
  const pid_t v1 = spawn({"/usr/bin/python3", client, "ws://127.0.0.1:" + std::to_string(port) + "/frames?source=mic", "3", dir + "/v1.jsonl"},
                         dir + "/v1.log");
  const pid_t v2 = spawn({"/usr/bin/python3", client, "ws://127.0.0.1:" + std::to_string(port) + "/frames?source=mic", "3", dir + "/v2.jsonl"},
                         dir + "/v2.log");
  EXPECT_EQ(wait_exit(v1, 20), 0) << slurp(dir + "/v1.log") << slurp(dir + "/serve.log");
  EXPECT_EQ(wait_exit(v2, 20), 0) << slurp(dir + "/v2.log");
  kill(serve, SIGTERM);
  EXPECT_EQ(wait_exit(serve, 15), 0) << slurp(dir + "/serve.log");
  wait_exit(player, 10);
  const std::string a = slurp(dir + "/v1.jsonl"), b = slurp(dir + "/v2.jsonl");
  EXPECT_GT(std::count(a.begin(), a.end(), '\n'), 120) << "3 s of 60 Hz frames from the server's microphone";
  EXPECT_NE(a.find("\"speech\":true"), std::string::npos) << "the viewers heard the utterance";
  EXPECT_NE(a.find("\"blendshapes\":{\"jawOpen\""), std::string::npos);
  // Both viewers receive the same frames (each from its own join time on): a frame index both saw
  // carries the same points.
  const auto line_of = [](const std::string& s, const std::string& key) {
    const auto p = s.find(key);
    return p == std::string::npos ? std::string() : s.substr(p, s.find('\n', p) - p);
  };
  const std::string key = "{\"frame\":150,";
  const std::string la = line_of(a, key), lb = line_of(b, key);
  ASSERT_FALSE(la.empty()) << a.substr(0, 300);
  EXPECT_EQ(la.substr(la.find("\"points\"")), lb.substr(lb.find("\"points\"")));
}

// The viewer as OBS' browser source loads it (?source=mic&transparent=1, tests/serve/mic_page.py): a
// real Chromium with no microphone of its own draws the server's microphone on the 3-D head.
TEST_F(Jack, ServeMicDrivesTheTransparentViewer) {
  const std::string dir = ::testing::TempDir() + "/servemicpage";
  std::system(("mkdir -p " + dir).c_str());
  // 4 s of silence first: the page's Chromium starts while it plays
  const pid_t player = spawn({JACK_PLAYER, data_dir() + "/stem-e2va/audio/CXYFNE10.wav", "sfobs", "4.0"}, dir + "/player.log");
  bool registered = false;
  for (int i = 0; i < 100 && !registered; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    registered = std::system(("jack_lsp -s " + server_ + " | grep -q sfobs:out").c_str()) == 0;
  }
  ASSERT_TRUE(registered) << slurp(dir + "/player.log");
  const int port = 30000 + (getpid() + 7) % 20000;
  const pid_t serve = spawn({SPEECHFACE_CLI, "serve", "--listen", "127.0.0.1:" + std::to_string(port), "--mic", "--backend", "portaudio",
                             "--device", "sfobs"},
                            dir + "/serve.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const pid_t page = spawn({"/usr/bin/python3", std::string(SPEECHFACE_SOURCE_DIR) + "/tests/serve/mic_page.py", std::to_string(port)},
                           dir + "/page.log");
  const int rc = wait_exit(page, 60);
  kill(serve, SIGTERM);
  EXPECT_EQ(wait_exit(serve, 15), 0) << slurp(dir + "/serve.log");
  wait_exit(player, 15);
  if (rc == 77 && !std::getenv("CI")) GTEST_SKIP() << slurp(dir + "/page.log");
  EXPECT_EQ(rc, 0) << slurp(dir + "/page.log") << slurp(dir + "/serve.log");
  std::cout << slurp(dir + "/page.log");
}

TEST_F(Jack, ListDevicesShowsJackClients) {
  const std::string out = ::testing::TempDir() + "/devices.txt";
  const pid_t p = spawn({SPEECHFACE_CLI, "live", "--list-devices"}, out);
  ASSERT_EQ(wait_exit(p, 30), 0);
  const std::string s = slurp(out);
  EXPECT_NE(s.find("portaudio:"), std::string::npos) << s;
  EXPECT_NE(s.find("rtaudio:"), std::string::npos) << s;
  EXPECT_NE(s.find("JACK"), std::string::npos) << s;
}

// A device that delivers nothing: the server is frozen (SIGSTOP) mid-stream. The 2 s watchdog ends
// the run with a clear error; the server then resumes and the next test can use it.
TEST_F(Jack, DeviceDeliveringNothingIsAClearErrorNoHang) {
  const std::string dir = ::testing::TempDir();
  const pid_t player = spawn({JACK_PLAYER, data_dir() + "/stem-e2va/audio/CXYFNE10.wav", "sfmute", "0.1"}, dir + "/mute_player.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  const pid_t live = spawn({SPEECHFACE_CLI, "live", "--model", kModel, "--backend", "rtaudio", "--device", "sfmute",
                            "--out", dir + "/mute.csv"},
                           dir + "/mute_live.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  kill(jackd_, SIGSTOP);  // the device stops delivering
  const int rc = wait_exit(live, 20);
  kill(jackd_, SIGCONT);
  wait_exit(player, 10);
  const std::string log = slurp(dir + "/mute_live.log");
  EXPECT_NE(rc, -1) << "live hung on a silent device\n" << log;
  EXPECT_EQ(rc, 1) << log;
  EXPECT_NE(log.find("no audio for 2 s"), std::string::npos) << log;
  EXPECT_NE(log.find("summary"), std::string::npos) << log;
  // The server may be wedged after the freeze: restart it for the tests after this one.
  stop_server();
  start_server();
}

TEST_F(Jack, ServerDyingMidStreamIsAClearErrorAndCleanExit) {
  for (const std::string backend : {"portaudio", "rtaudio"}) {
    if (!up_) start_server();
    ASSERT_TRUE(up_);
    const std::string dir = ::testing::TempDir();
    const std::string client = "sfgone_" + backend;
    const pid_t player = spawn({JACK_PLAYER, data_dir() + "/stem-e2va/audio/CXYFNE10.wav", client, "0.1"}, dir + "/gone_player.log");
    std::this_thread::sleep_for(std::chrono::milliseconds(800));
    const pid_t live = spawn({SPEECHFACE_CLI, "live", "--model", kModel, "--backend", backend, "--device", client,
                              "--out", dir + "/gone.csv"},
                             dir + "/gone_live.log");
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    kill(jackd_, SIGKILL);  // the device vanishes
    waitpid(jackd_, nullptr, 0);
    jackd_ = -1;
    up_ = false;
    const int rc = wait_exit(live, 20);
    wait_exit(player, 5);
    const std::string log = slurp(dir + "/gone_live.log");
    EXPECT_NE(rc, -1) << backend << ": live hung after the server died\n" << log;
    EXPECT_EQ(rc, 1) << backend << "\n" << log;
    EXPECT_NE(log.find("error:"), std::string::npos) << log;
    EXPECT_NE(log.find("summary"), std::string::npos) << log;
    EXPECT_FALSE(io::file_exists(dir + "/gone.csv.tmp." + std::to_string(live)));
  }
  start_server();
}
}  // namespace
