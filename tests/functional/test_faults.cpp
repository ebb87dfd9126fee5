// Fault injection through the command line: a closed stdout, a full disk (file-size limit), an
// unreachable UDP peer, an unresolvable host, SIGINT during training. Each: a clear error or the
// documented recovery, no hang, no half-written output, no temporary file left behind.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <thread>

#include "common.h"

using namespace speechface;

namespace {
struct Shell {
  int code;
  std::string err;
};
// Runs a bash command line with a 60 s timeout; code = exit status of the speechface process as the
// command reports it (the command echoes it to the file status.txt).
Shell shell(const std::string& cmd) {
  const std::string dir = ::testing::TempDir();
  const std::string err = dir + "/fault_err." + std::to_string(getpid()) + ".txt";
  const std::string full = "timeout 60 bash -c '" + cmd + "' 2>" + err;
  const int st = std::system(full.c_str());
  std::ifstream in(err);
  std::stringstream ss;
  ss << in.rdbuf();
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, ss.str()};
}
std::string cli() { return SPEECHFACE_CLI; }
std::string tmp(const std::string& n) { return ::testing::TempDir() + "/" + std::to_string(getpid()) + "-" + n; }
std::string stem(const std::string& rel) { return data_dir() + "/stem-e2va/" + rel; }
bool any_temp_left(const std::string& path) {
  const std::string cmd = "ls " + path + ".tmp.* >/dev/null 2>&1";
  return std::system(cmd.c_str()) == 0;
}
const std::string kBuiltin = std::string(SPEECHFACE_SOURCE_DIR) + "/models/builtin/stem-pooled.sfm";
}  // namespace

TEST(Faults, ClosedStdoutIsAnErrorNotADeathBySignal) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE10.wav");
  // head exits after 100 bytes; the pipeline's later writes get EPIPE.
  const auto r = shell(cli() + " live --model " + kBuiltin + " --input " + stem("audio/CXYFNE10.wav") +
                       " | head -c 100 >/dev/null; exit ${PIPESTATUS[0]}");
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("stdout"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("Broken pipe"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("summary"), std::string::npos) << r.err;
}

TEST(Faults, FullDiskLeavesNoHalfWrittenFile) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE10.wav");
  // ulimit -f 8: files may not grow past 8 KiB (the write fails with EFBIG).
  const std::string csv = tmp("full.csv"), model = tmp("full.sfm"), live = tmp("full_live.csv");
  auto r = shell("ulimit -f 8; " + cli() + " synth --model " + kBuiltin + " --audio " + stem("audio/CXYFNE10.wav") + " --out " + csv);
  EXPECT_NE(r.code, 0) << r.err;
  EXPECT_NE(r.err.find(csv), std::string::npos) << r.err;
  EXPECT_FALSE(io::file_exists(csv));
  EXPECT_FALSE(any_temp_left(csv));

  const std::string man = tmp("full.tsv");
  std::ofstream(man) << "utt\taudio\ttrajectory\tlabels\nCXYFNE01\t" << stem("audio/CXYFNE01.wav") << "\t"
                     << stem("ema/CXYFNE01.csv") << "\t\n";
  r = shell("ulimit -f 8; " + cli() + " train --manifest " + man + " --out " + model);
  EXPECT_NE(r.code, 0) << r.err;
  EXPECT_NE(r.err.find(model), std::string::npos) << r.err;
  EXPECT_FALSE(io::file_exists(model));
  EXPECT_FALSE(any_temp_left(model));

  r = shell("ulimit -f 8; " + cli() + " live --model " + kBuiltin + " --input " + stem("audio/CXYFNE10.wav") + " --out " + live);
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find(live), std::string::npos) << r.err;
  EXPECT_FALSE(io::file_exists(live));
  EXPECT_FALSE(any_temp_left(live));
}

TEST(Faults, UnreachableUdpPeerIsCountedNotFatal) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE10.wav");
  // Port 9 (discard) on loopback with nothing listening: ICMP port unreachable, sends then fail.
  const auto r = shell(cli() + " live --model " + kBuiltin + " --input " + stem("audio/CXYFNE10.wav") + " --sink udp://127.0.0.1:9");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("not delivered"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("summary"), std::string::npos) << r.err;
}

TEST(Faults, UnresolvableHostIsAClearError) {
  const auto r = shell(cli() + " live --model " + kBuiltin + " --input /dev/null --sink udp://no-such-host.invalid:9");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("no-such-host.invalid"), std::string::npos) << r.err;
}

TEST(Faults, SigintDuringTrainingLeavesNothingBehind) {
  REQUIRE_DATA("stem-e2va/all.tsv");
  const std::string out = tmp("interrupted.sfm");
  for (int delay_ms : {300, 900, 1500}) {  // while loading, while training, around the write
    const pid_t pid = fork();
    if (pid == 0) {
      const std::string man = stem("all.tsv");
      freopen("/dev/null", "w", stderr);
      execl(SPEECHFACE_CLI, SPEECHFACE_CLI, "train", "--manifest", man.c_str(), "--out", out.c_str(), nullptr);
      _exit(127);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    kill(pid, SIGINT);
    int st = 0;
    waitpid(pid, &st, 0);
    if (WIFEXITED(st) && WEXITSTATUS(st) == 0) {  // finished before the signal: a complete model
      EXPECT_NO_THROW(models::load_model(out));
      std::remove(out.c_str());
      continue;
    }
    EXPECT_TRUE(WIFSIGNALED(st) && WTERMSIG(st) == SIGINT) << "delay " << delay_ms << " status " << st;
    EXPECT_FALSE(io::file_exists(out)) << "delay " << delay_ms;
    EXPECT_FALSE(any_temp_left(out)) << "delay " << delay_ms;
  }
}

// On a machine with no sound card and no audio server, the audio libraries' own messages (pages of
// "ALSA lib ...", RtAudio's PulseAudio warnings, libjack's connection failures) are routed away:
// --list-devices prints our lines only, and a missing device is one error line.
TEST(Faults, AudioLibraryNoiseBecomesOneLine) {
  const std::string env = "JACK_DEFAULT_SERVER=sf-none-$$ PULSE_SERVER=unix:/nonexistent ";
  const std::string out = tmp("devices.txt");
  auto r = shell(env + cli() + " live --list-devices >" + out);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "") << "library noise on stderr";
  std::ifstream in(out);
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_NE(ss.str().find("portaudio:"), std::string::npos) << ss.str();
  EXPECT_NE(ss.str().find("rtaudio:"), std::string::npos) << ss.str();
  for (const char* backend : {"portaudio", "rtaudio"}) {
    r = shell(env + cli() + " live --quiet --backend " + backend + " --duration 1 --out " + tmp("none.csv"));
    EXPECT_EQ(r.code, 1) << backend << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << backend << ": one line expected, got\n" << r.err;
    EXPECT_EQ(r.err.rfind(std::string("speechface: error: ") + backend + ": ", 0), 0u) << r.err;
    EXPECT_EQ(r.err.find("ALSA lib"), std::string::npos) << r.err;
  }
}
