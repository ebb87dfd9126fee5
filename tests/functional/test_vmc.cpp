// The VMC protocol sink against a real OSC receiver (a liblo server thread, the library avatar-app
// plug-ins and liblo-tools' oscdump are built on): `speechface live --input` of a real utterance,
// paced in real time, into vmc://127.0.0.1:PORT. Every frame must arrive as one bundle of
// /VMC/Ext/Blend/Val ,sf messages with the chosen name set followed by exactly one Apply, values in
// [0, 1], equal to offline `synth --controls-out` of the same file.
#include <arpa/inet.h>
#include <lo/lo.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>
#include <fstream>
#include <mutex>
#include <sstream>

#include "common.h"
#include "models/eval.h"

using namespace speechface;

namespace {
const std::string kModel = std::string(SPEECHFACE_SOURCE_DIR) + "/models/builtin/stem-pooled.sfm";
std::string tmp(const std::string& name) { return ::testing::TempDir() + "/" + std::to_string(getpid()) + "-vmc-" + name; }

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int run(const std::string& args, std::string* err) {
  const std::string err_path = tmp("stderr.txt");
  const int status = std::system((std::string(SPEECHFACE_CLI) + " " + args + " >/dev/null 2>" + err_path).c_str());
  *err = slurp(err_path);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

struct Message {
  std::string path, types, name;
  float value = NAN;
};

// What a receiving app sees: bundles of messages, in arrival order.
struct Receiver {
  std::mutex mu;
  std::vector<std::vector<Message>> bundles;
  int in_bundle = 0, loose = 0;
  lo_server_thread st = nullptr;
  int port = 0;

  Receiver() {
    st = lo_server_thread_new_with_proto(nullptr, LO_UDP, nullptr);
    lo_server_add_bundle_handlers(
        lo_server_thread_get_server(st),
        [](lo_timetag, void* u) -> int {
          auto* r = static_cast<Receiver*>(u);
          std::lock_guard<std::mutex> l(r->mu);
          r->bundles.emplace_back();
          ++r->in_bundle;
          return 0;
        },
        [](void* u) -> int {
          auto* r = static_cast<Receiver*>(u);
          std::lock_guard<std::mutex> l(r->mu);
          --r->in_bundle;
          return 0;
        },
        this);
    lo_server_thread_add_method(
        st, nullptr, nullptr,
        [](const char* path, const char* types, lo_arg** argv, int argc, lo_message, void* u) -> int {
          auto* r = static_cast<Receiver*>(u);
          std::lock_guard<std::mutex> l(r->mu);
          Message m{path, types, "", NAN};
          if (argc == 2 && types[0] == 's' && types[1] == 'f') {
            // OSC arguments are 4-byte aligned: read them as bytes, not through the (8-byte) lo_arg union
            m.name = reinterpret_cast<const char*>(argv[0]);
            std::memcpy(&m.value, reinterpret_cast<const char*>(argv[1]), sizeof m.value);
          }
          if (r->in_bundle > 0) r->bundles.back().push_back(m);
          else ++r->loose;
          return 0;
        },
        this);
    lo_server_thread_start(st);
    port = lo_server_thread_get_port(st);
  }
  ~Receiver() {
    lo_server_thread_stop(st);
    lo_server_thread_free(st);
  }
};

// Column `name` of a CSV with a header.
std::vector<double> column(const std::string& csv, const std::string& name) {
  std::istringstream in(csv);
  std::string line, cell;
  std::getline(in, line);
  std::istringstream h(line);
  int idx = -1, k = 0;
  while (std::getline(h, cell, ',')) {
    if (cell == name) idx = k;
    ++k;
  }
  std::vector<double> v;
  if (idx < 0) return v;
  while (std::getline(in, line)) {
    std::istringstream r(line);
    for (int i = 0; std::getline(r, cell, ','); ++i)
      if (i == idx) v.push_back(std::stod(cell));
  }
  return v;
}

double corr(const std::vector<double>& a, const std::vector<double>& b) {
  const std::vector<uint8_t> mask(a.size(), 1);
  return models::pearson(a.data(), b.data(), static_cast<int64_t>(a.size()), 1, 1, mask);
}

void check_vmc(const std::string& names, const std::vector<std::string>& expected, const std::string& offline_column,
               const std::string& aperture_ctl) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE11.wav");
  const std::string wav = data_dir() + "/stem-e2va/audio/CXYFNE11.wav";
  const std::string off = tmp("off.csv"), ctl = tmp("ctl.csv");
  std::string err;
  ASSERT_EQ(run("synth --model " + kModel + " --audio " + wav + " --smoother causal-triangular --energy-ref live --out " + off +
                    " --controls-out " + ctl,
                &err),
            0)
      << err;
  const std::string ctl_csv = slurp(ctl), off_csv = slurp(off);
  const auto want = column(ctl_csv, offline_column);
  ASSERT_GT(want.size(), 150u);

  Receiver rx;
  ASSERT_GT(rx.port, 0);
  ASSERT_EQ(run("live --model " + kModel + " --input " + wav + " --realtime --sink vmc://127.0.0.1:" +
                    std::to_string(rx.port) + " --vmc-names " + names,
                &err),
            0)
      << err;
  EXPECT_NE(err.find("vmc (" + names + " names) to 127.0.0.1:" + std::to_string(rx.port)), std::string::npos) << err;
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the last datagrams
  std::lock_guard<std::mutex> l(rx.mu);
  EXPECT_EQ(rx.loose, 0) << "messages outside a bundle";
  ASSERT_EQ(rx.bundles.size(), want.size()) << "one bundle per frame (loopback, paced: nothing lost)";
  std::vector<double> got, aperture_series;
  for (size_t b = 0; b < rx.bundles.size(); ++b) {
    const auto& msgs = rx.bundles[b];
    ASSERT_EQ(msgs.size(), expected.size() + 1) << "bundle " << b;
    for (size_t i = 0; i < expected.size(); ++i) {
      ASSERT_EQ(msgs[i].path, "/VMC/Ext/Blend/Val") << "bundle " << b;
      ASSERT_EQ(msgs[i].types, "sf");
      ASSERT_EQ(msgs[i].name, expected[i]);
      ASSERT_TRUE(msgs[i].value >= 0.0f && msgs[i].value <= 1.0f) << msgs[i].name << " = " << msgs[i].value;
      if (msgs[i].name == expected[0]) got.push_back(msgs[i].value);
      if (msgs[i].name == aperture_ctl) aperture_series.push_back(msgs[i].value);
    }
    ASSERT_EQ(msgs.back().path, "/VMC/Ext/Blend/Apply") << "bundle " << b << ": Apply last, exactly once";
    ASSERT_EQ(msgs.back().types, "");
  }
  // The receiver's values are the offline controls (float on the wire, 4 decimals in the CSV).
  double max_err = 0;
  for (size_t t = 0; t < want.size(); ++t) max_err = std::max(max_err, std::fabs(got[t] - want[t]));
  EXPECT_LT(max_err, 6e-5) << names << ": " << expected[0] << " received vs synth --controls-out";
  // The opening control follows the offline synthesized aperture.
  std::vector<double> ap = column(off_csv, "UL_z"), ll = column(off_csv, "LL_z");
  for (size_t t = 0; t < ap.size(); ++t) ap[t] -= ll[t];
  const double r = corr(aperture_series, ap);
  EXPECT_GT(r, 0.75) << aperture_ctl << " vs offline aperture";
  std::cerr << "vmc " << names << ": " << rx.bundles.size() << " bundles, " << aperture_ctl << " r with offline aperture "
            << r << "\n";
}
}  // namespace

TEST(Vmc, Vrm0NamesReachARealOscReceiver) { check_vmc("vrm0", {"A", "I", "U", "E", "O"}, "vis_aa", "A"); }

TEST(Vmc, Vrm1NamesReachARealOscReceiver) { check_vmc("vrm1", {"aa", "ih", "ou", "ee", "oh"}, "vis_aa", "aa"); }

TEST(Vmc, ArkitNamesReachARealOscReceiver) {
  check_vmc("arkit",
            {"jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthStretchLeft", "mouthStretchRight", "mouthSmileLeft",
             "mouthSmileRight", "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft", "mouthUpperUpRight"},
            "bs_jawOpen", "jawOpen");
}

TEST(Vmc, UnresolvableHostIsAClearError) {
  std::string err;
  const int rc = run("live --model " + kModel + " --input /dev/null --sink vmc://no-such-host.invalid:39539", &err);
  EXPECT_EQ(rc, 1);
  EXPECT_NE(err.find("cannot resolve no-such-host.invalid"), std::string::npos) << err;
  EXPECT_EQ(run("live --model " + kModel + " --input /dev/null --sink vmc://127.0.0.1:99999", &err), 1);
  EXPECT_NE(err.find("port must be 1-65535"), std::string::npos) << err;
  EXPECT_NE(run("live --model " + kModel + " --input /dev/null --sink vmc://127.0.0.1 --vmc-names vrm2", &err), 0) << err;
  EXPECT_NE(err.find("vrm2"), std::string::npos) << err;
}

// Nobody listening: the datagrams are refused; the run neither stalls nor fails, and says so.
TEST(Vmc, UnreachablePortIsCountedNotFatal) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE11.wav");
  int fd = socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&a), len), 0);
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);  // a port that was free a moment ago and now has no listener
  std::string err;
  const auto t0 = std::chrono::steady_clock::now();
  const int rc = run("live --model " + kModel + " --input " + data_dir() + "/stem-e2va/audio/CXYFNE11.wav --sink vmc://127.0.0.1:" +
                         std::to_string(ntohs(a.sin_port)),
                     &err);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(rc, 0) << err;
  EXPECT_LT(s, 20.0);
  EXPECT_NE(err.find("frame queue 0 frames"), std::string::npos) << err;
}
