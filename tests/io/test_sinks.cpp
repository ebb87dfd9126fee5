// io's network sinks beside the sinks (io/sinks.h), driven as a session's sink thread drives them:
// begin with a layout, write frames, finish. The receivers are the wire's own: a UDP socket reading
// the JSON datagrams, liblo's server reading the OSC messages.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <lo/lo.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <thread>
#include <utility>

#include "engine/frame.h"
#include "io/sinks.h"
#include "models/model.h"

using namespace speechface;

namespace {
// Frames of the built-in model's shape: PCs, points and controls that say which frame they are.
struct Frames {
  const models::Model& model = models::builtin_model();
  models::ControlCalibration calibration = models::calibrate_controls(model);
  engine::FrameLayout layout = engine::make_frame_layout(model.point_columns, model.pca.n_components, calibration, {});
  engine::FaceFrame frame(int64_t i) const {
    engine::FaceFrame f;
    f.index = i;
    f.pose_time_s = i / 60.0;
    f.capture_time_s = f.pose_capture_time_s = 100.0 + i / 60.0;
    f.emit_time_s = f.capture_time_s + 0.05;
    f.speech = i % 2 == 0;
    f.energy_db = -20.0 - i;
    f.aperture_mm = 1.5 + i;
    f.n_pcs = model.pca.n_components;
    f.n_dims = model.pca.n_dims;
    for (int k = 0; k < f.n_pcs; ++k) f.pcs[k] = i + 0.01 * k;
    for (int d = 0; d < f.n_dims; ++d) f.points[d] = i * 10.0 + d;
    f.has_controls = true;
    for (int c = 0; c < models::kNumControls; ++c) f.controls[c] = static_cast<float>((i + c) % 10) / 10.0f;
    return f;
  }
};
}  // namespace

TEST(Sinks, UdpJsonDatagramsCarryEveryFieldInOrder) {
  const int rx = socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(bind(rx, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  socklen_t len = sizeof addr;
  getsockname(rx, reinterpret_cast<sockaddr*>(&addr), &len);
  timeval tv{2, 0};
  setsockopt(rx, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  const Frames fr;
  auto sink = io::make_sink("udp://127.0.0.1:" + std::to_string(ntohs(addr.sin_port)), "");
  sink->begin(fr.layout);
  for (int i = 0; i < 30; ++i) ASSERT_TRUE(sink->write(fr.frame(i))) << sink->error();
  ASSERT_TRUE(sink->finish());
  char buf[65536];
  int n_rx = 0;
  for (; n_rx < 30; ++n_rx) {
    const ssize_t n = recv(rx, buf, sizeof buf, 0);
    if (n <= 0) break;
    const auto j = nlohmann::json::parse(std::string(buf, static_cast<size_t>(n)));
    const auto want = fr.frame(n_rx);
    EXPECT_EQ(j["frame"].get<int64_t>(), n_rx);
    EXPECT_EQ(j["pcs"].size(), static_cast<size_t>(want.n_pcs));
    EXPECT_NEAR(j["pcs"][1].get<double>(), want.pcs[1], 1e-6);
    EXPECT_NEAR(j["points"]["UL_z"].get<double>(), want.points[fr.calibration.points.ul_v], 1e-3);
    EXPECT_NEAR(j["aperture_mm"].get<double>(), want.aperture_mm, 1e-3);
    EXPECT_EQ(j["speech"].get<bool>(), want.speech);
    EXPECT_NEAR(j["capture_time_s"].get<double>(), want.capture_time_s, 1e-6);
    EXPECT_TRUE(j.contains("emit_time_s"));
    EXPECT_NEAR(j["blendshapes"]["jawOpen"].get<double>(), want.controls[models::kJawOpen], 1e-4);
  }
  close(rx);
  EXPECT_EQ(n_rx, 30);
}

TEST(Sinks, OscMessagesCarryThePoseAsLibloReadsIt) {
  struct Got {
    std::atomic<int> n{0}, argc{0}, n_controls{0};
    std::atomic<int64_t> index{-1};
    std::atomic<double> first_pc{0}, aperture{0};
  } got;
  lo_server_thread st = lo_server_thread_new_with_proto(nullptr, LO_UDP, nullptr);
  ASSERT_NE(st, nullptr);
  lo_server_thread_add_method(
      st, "/speechface/frame", nullptr,
      [](const char*, const char* types, lo_arg** argv, int argc, lo_message, void* user) -> int {
        auto* g = static_cast<Got*>(user);
        g->argc.store(argc);
        if (argc > 6 && std::string(types).rfind("hdddif", 0) == 0) {
          // liblo's arguments sit in the message's bytes, not aligned for an int64: copied out whole.
          int64_t index;
          float aperture, pc0;
          std::memcpy(&index, static_cast<const void*>(argv[0]), sizeof index);
          std::memcpy(&aperture, static_cast<const void*>(argv[5]), sizeof aperture);
          std::memcpy(&pc0, static_cast<const void*>(argv[6]), sizeof pc0);
          g->index.store(index);
          g->aperture.store(aperture);
          g->first_pc.store(pc0);
        }
        g->n.fetch_add(1);
        return 0;
      },
      &got);
  lo_server_thread_add_method(
      st, "/speechface/controls", nullptr,
      [](const char*, const char*, lo_arg**, int, lo_message, void* user) -> int {
        static_cast<Got*>(user)->n_controls.fetch_add(1);
        return 0;
      },
      &got);
  lo_server_thread_start(st);
  const int port = lo_server_thread_get_port(st);
  const Frames fr;
  auto sink = io::make_sink("osc://127.0.0.1:" + std::to_string(port), "");
  sink->begin(fr.layout);
  for (int i = 0; i < 30; ++i) ASSERT_TRUE(sink->write(fr.frame(i))) << sink->error();
  ASSERT_TRUE(sink->finish());
  for (int i = 0; i < 200 && got.n.load() < 30; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  lo_server_thread_stop(st);
  lo_server_thread_free(st);
  EXPECT_EQ(got.n.load(), 30);
  EXPECT_EQ(got.n_controls.load(), 30);
  EXPECT_EQ(got.argc.load(), 6 + fr.model.pca.n_components + fr.model.pca.n_dims);
  const auto last = fr.frame(29);  // UDP in order on loopback: the last message is the last frame
  EXPECT_EQ(got.index.load(), 29);
  EXPECT_NEAR(got.aperture.load(), last.aperture_mm, 1e-5);
  EXPECT_NEAR(got.first_pc.load(), last.pcs[0], 1e-5);
}

TEST(Sinks, BadSpecsAreClearErrors) {
  EXPECT_THROW(io::make_sink("tcp://x:1", ""), std::invalid_argument);
  EXPECT_THROW(io::make_sink("udp://nohostport", ""), std::invalid_argument);
  try {
    io::make_sink("udp://no-such-host.invalid:9", "");
    FAIL() << "an unresolvable host was accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("no-such-host.invalid"), std::string::npos) << e.what();
  }
}
