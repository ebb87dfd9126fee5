#include "ws_session.h"

#include <cmath>
#include <deque>

#include "io/frame_binary.h"
#include "io/frame_text.h"
#include "engine/queue.h"
#include "stream_protocol.h"

namespace speechface::io {
namespace {

// One WebSocket: a client's /stream or a /frames viewer of the mic. A stream's audio is pushed into
// its engine::Stream and the frames it completes are taken out in the same handler (Stream::next),
// so a frame waits for nothing but its own audio and the write. Its Stream is built on the server's
// builder thread while the session stops reading (TCP holds the client's audio meanwhile).
class StreamSession final : public WsSession, public std::enable_shared_from_this<StreamSession> {
 public:
  StreamSession(tcp::socket socket, Server::Impl& srv, Loop& loop, bool viewer)
      : ws_(std::move(socket)), srv_(srv), loop_(loop), viewer_(viewer) {
    // A real-time feed: stale frames are useless, so the kernel holds at most ~1 s of them (no send
    // buffer autotuning to megabytes); past that the send queue drops and counts.
    beast::error_code ignored;
    beast::get_lowest_layer(ws_).socket().set_option(net::socket_base::send_buffer_size(kSendBufferBytes), ignored);
    beast::get_lowest_layer(ws_).socket().set_option(tcp::no_delay(true), ignored);
  }

  void start(http::request<http::string_body> req) override {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.read_message_max(srv_.cfg.max_message_bytes + 65536);  // backstop; our own limit names the size
    ws_.async_accept(req, [self = shared_from_this()](beast::error_code ec) { self->on_accept(ec); });
  }

  void broadcast(const std::string& text) override { queue_frame_text(text); }  // viewers of the mic
  bool closed() override {
    if (!gone_ || writing_ || building_) return false;
    drop_stream();
    return true;
  }
  bool viewer() const override { return viewer_; }
  void shut_down() override {
    if (gone_ || closing_) return;
    close_code_ = websocket::close_code::going_away;
    close_reason_ = "server shutting down";
    if (building_) shutdown_pending_ = true;  // on_built finishes it
    else if (stream_) finish_stream();
    else fail(websocket::close_code::going_away, "server shutting down");
  }

 private:
  void on_accept(beast::error_code ec) {
    if (ec) {
      gone_ = true;
      return;
    }
    accepted_ = true;  // writes may start now (none may overlap the handshake's own)
    if (viewer_) {  // what a /stream hello answers, for the server's own microphone
      const auto& session = *srv_.mic_session;
      const engine::FrameLayout& layout = session.layout();
      Json bs = Json::array(), vis = Json::array();
      for (int c : layout.blendshapes) bs.push_back(layout.name(c));
      for (int c : layout.visemes) vis.push_back(layout.name(c, layout.name_set));
      Json hello = {{"hello",
                     {{"source", "mic"},
                      {"model", srv_.cfg.model_name},
                      {"latency_budget_ms", std::round(10000.0 * session.budget().total_s()) / 10},
                      {"points", srv_.model.point_columns},
                      {"blendshapes", layout.controls ? bs : Json::array()},
                      {"visemes", layout.controls ? vis : Json::array()}}}};
      queue_text(hello.dump());
    }
    write_next();  // anything queued during the handshake (a shutdown's close)
    read();
  }

  void read() {
    ws_.async_read_some(buf_, 65536, [self = shared_from_this()](beast::error_code ec, size_t n) { self->on_read(ec, n); });
  }

  void on_read(beast::error_code ec, size_t) {
    if (ec) {  // disconnect (mid-stream or after our close): the stream goes with it
      gone_ = true;
      drop_stream();
      return;
    }
    if (closing_) return;
    if (buf_.size() > srv_.cfg.max_message_bytes) {
      return fail(websocket::close_code::too_big,
                  "message over " + std::to_string(srv_.cfg.max_message_bytes) + " bytes");
    }
    if (!ws_.is_message_done()) return read();
    const bool text = ws_.got_text();
    const auto data = buf_.cdata();
    const auto* bytes = static_cast<const uint8_t*>(data.data());
    const size_t n = data.size();
    // Close codes: 1008 a bad hello, 1003 text where audio was expected, 1007 audio that is not
    // whole frames, 1011 an internal failure.
    auto code = websocket::close_code::policy_error;
    try {
      if (viewer_) {
        // viewers only listen; anything they send is ignored
      } else if (!hello_done_) {
        if (!text) throw std::invalid_argument("hello: the first message must be a JSON text message");
        on_hello(std::string(reinterpret_cast<const char*>(bytes), n));
      } else if (text) {
        code = websocket::close_code::unknown_data;
        parse_end(std::string(reinterpret_cast<const char*>(bytes), n));
        ended_ = true;
        finish_stream();  // the last frames, then {"end"} and close 1000
      } else if (ended_) {
        code = websocket::close_code::unknown_data;
        throw std::invalid_argument("audio after {\"end\": true}");
      } else {
        code = websocket::close_code::bad_payload;
        on_audio(bytes, n);
      }
    } catch (const std::invalid_argument& e) {
      buf_.consume(buf_.size());
      return fail(code, e.what());
    } catch (const std::exception& e) {
      buf_.consume(buf_.size());
      return fail(websocket::close_code::internal_error, e.what());
    }
    buf_.consume(buf_.size());
    if (!building_ && !closing_) read();
  }

  void on_hello(const std::string& text) {
    hello_ = parse_hello(text);
    if (srv_.stopping || srv_.unready) throw std::runtime_error("server shutting down");
    if (!srv_.reserve_stream())
      return fail(websocket::close_code::try_again_later,
                  "server full: " + std::to_string(srv_.cfg.max_streams) + " streams open (--max-streams)");
    reserved_ = hello_done_ = building_ = true;
    engine::StreamConfig config = srv_.cfg.stream;
    config.calibration = &srv_.calibration;
    config.controls.enabled = hello_.controls != "none";
    const auto preset = engine::resolve_preset(srv_.model, config, hello_.low_latency, &srv_.twin_calibration);
    const models::Model* model = preset.model;
    engine::StreamConfig sc = preset.config;
    const double rate_hz = hello_.sample_rate_hz;
    net::post(srv_.builder, [self = shared_from_this(), model, sc, rate_hz, low_latency = hello_.low_latency]() mutable {
      auto built = std::make_shared<std::unique_ptr<engine::Stream>>();
      std::string error;
      double& compute_s = self->srv_.built_compute_s[low_latency ? 1 : 0];  // timed once, by the first stream
      sc.known_compute_s = compute_s;
      try {
        *built = std::make_unique<engine::Stream>(*model, sc, rate_hz);
        compute_s = (*built)->latency_budget().compute_s;
      } catch (const std::exception& e) {
        error = e.what();
      }
      net::post(self->ws_.get_executor(), [self, built, error] { self->on_built(std::move(*built), error, self->hello_.low_latency); });
    });
  }

  void on_built(std::unique_ptr<engine::Stream> stream, const std::string& error, bool low_latency) {
    building_ = false;
    if (gone_) return drop_stream();  // the client left while it was built
    if (!error.empty()) return fail(websocket::close_code::policy_error, error);
    stream_ = std::move(stream);
    stream_->share_scratch(&loop_.scratch);  // the loop's weigher scratch (its own where it does not fit)
    const models::Model& model = low_latency && srv_.model.low_latency_twin ? *srv_.model.low_latency_twin : srv_.model;
    srv_.metrics.streams_total++;
    start_s_ = engine::steady_now_s();
    layout_ = stream_->layout();
    if (hello_.controls == "vrm0" || hello_.controls == "vrm1") layout_.blendshapes.clear();
    if (hello_.controls == "vrm0") layout_.name_set = "vrm0";
    const double budget_ms = 1000.0 * stream_->latency_budget().total_s();
    Json bs = Json::array(), vis = Json::array();
    for (int c : layout_.blendshapes) bs.push_back(layout_.name(c));
    for (int c : layout_.visemes) vis.push_back(layout_.name(c, layout_.name_set));
    Json hello = {{"hello",
                   {{"server", "speechface"},
                    {"stream_id", srv_.replica_id + "-" + std::to_string(srv_.streams_started.fetch_add(1) + 1)},
                    {"model", &model == &srv_.model ? srv_.cfg.model_name : srv_.cfg.model_name + ", low-latency twin (20 ms window)"},
                    {"sample_rate", hello_.sample_rate_hz},
                    {"analysis_rate_hz", model.analysis.sample_rate_hz},
                    {"frame_rate_hz", model.analysis.frame_rate_hz},
                    {"window_ms", model.analysis.window_ms},
                    {"low_latency", hello_.low_latency},
                    {"frames", hello_.binary_frames ? "binary" : "json"},
                    {"latency_budget_ms", std::round(budget_ms * 10) / 10},
                    {"smoother_delay_frames", stream_->delay_frames()},
                    {"points", model.point_columns},
                    {"n_pcs", model.pca.n_components},
                    {"controls", hello_.controls},
                    {"blendshapes", layout_.controls ? bs : Json::array()},
                    {"visemes", layout_.controls ? vis : Json::array()},
                    {"measures", models::describe_support(calibration(low_latency))}}}};
    queue_text(hello.dump());
    if (shutdown_pending_) return finish_stream();
    read();
  }

  const models::ControlCalibration& calibration(bool low_latency) const {
    return low_latency && srv_.model.low_latency_twin ? srv_.twin_calibration : srv_.calibration;
  }

  void on_audio(const uint8_t* bytes, size_t n) {
    const size_t frames = decode_audio(hello_, bytes, n, scratch_);
    if (!frames) return;
    // Faster than max_speed x real time (after a burst allowance): dropped and counted, not queued.
    const double now_s = engine::steady_now_s();
    const double allowed = hello_.sample_rate_hz * (srv_.cfg.max_speed * (now_s - start_s_) + kBurstS);
    if (static_cast<double>(samples_in_ + frames) > allowed) {
      const uint64_t blocks = (frames + engine::kMaxBlockFrames - 1) / engine::kMaxBlockFrames;
      throttled_blocks_ += blocks;
      srv_.metrics.audio_blocks_dropped += blocks;
      return;
    }
    samples_in_ += frames;
    // The message's audio, mixed to mono in place, lent to the stream; then every frame it completes.
    engine::mix_to_mono(scratch_.data(), frames, hello_.channels, scratch_.data());
    stream_->push(scratch_.data(), frames, now_s);
    take_frames();
  }

  // Every frame the pushed audio completed, then one write: binary frames made together go out in
  // one message (one send instead of one a frame).
  void take_frames() {
    while (const engine::FaceFrame* f = stream_->next()) {
      if (f->pose_capture_time_s > 0) srv_.metrics.latency.record_shared(1000.0 * (f->emit_time_s - f->pose_capture_time_s));
      queue_frame(*f);
    }
    write_next();
  }

  // The end of the input (the client's end, or the drain): the rest analysed as offline, the last
  // frames, the end message, the close.
  void finish_stream() {
    if (!stream_) return;
    stream_->end_input();
    take_frames();
    Json end = {{"end", {{"frames", frames_sent_}, {"frames_dropped", send_dropped_},
                         {"audio_blocks_dropped", throttled_blocks_}}}};
    drop_stream();
    queue_text(end.dump());
    close_after_writes(close_code_, close_reason_);
  }

  void drop_stream() {
    stream_.reset();
    if (reserved_) {
      reserved_ = false;
      srv_.release_stream();
    }
  }

  // A frame to send (take_frames writes): a text message of its own (JSON), or a record in the binary
  // message being filled (all the frames that wait behind a write in flight go out in one message).
  void queue_frame(const engine::FaceFrame& f) {
    if (!admit_frame()) return;
    if (!hello_.binary_frames) {
      outq_.push_back({json_frame(f, layout_), false, 1});
    } else {
      const bool in_flight = writing_ && outq_.size() == 1;  // the front's bytes are being written
      if (outq_.empty() || !outq_.back().binary || in_flight || outq_.back().frames >= kMaxBinaryFrames) {
        outq_.push_back({std::string(), true, 0});
        begin_binary_frames(outq_.back().data, layout_);
      }
      append_binary_frame(outq_.back().data, f, layout_);
      ++outq_.back().frames;
    }
  }

  void queue_frame_text(std::string text) {
    if (!admit_frame()) return;
    outq_.push_back({std::move(text), false, 1});
    write_next();
  }

  bool admit_frame() {
    // A viewer joins when its handshake completes: the mic's frames before that are not its own, and
    // writing one while async_accept still writes the handshake response would corrupt the stream
    // (found by the device test under ASan timing: the client saw "incorrect masking").
    if (gone_ || closing_ || !accepted_) return false;
    if (queued_frames_ >= srv_.cfg.send_queue_frames) {  // a slow reader: drop, count, never wait
      ++send_dropped_;
      srv_.metrics.frames_dropped++;
      return false;
    }
    srv_.metrics.frames_total++;
    ++frames_sent_;
    ++queued_frames_;
    return true;
  }

  void queue_text(std::string text) {
    if (gone_) return;
    outq_.push_back({std::move(text), false, 0});
    write_next();
  }

  void write_next() {
    if (writing_ || gone_ || !accepted_) return;
    if (outq_.empty()) {
      if (closing_ && !close_sent_) {
        close_sent_ = true;
        writing_ = true;
        ws_.async_close(websocket::close_reason(close_code_, close_reason_), [self = shared_from_this()](beast::error_code) {
          self->writing_ = false;
          self->gone_ = true;
          self->drop_stream();
        });
      }
      return;
    }
    writing_ = true;
    ws_.binary(outq_.front().binary);
    ws_.async_write(net::buffer(outq_.front().data), [self = shared_from_this()](beast::error_code ec, size_t) {
      self->writing_ = false;
      self->queued_frames_ -= self->outq_.front().frames;
      self->outq_.pop_front();
      if (ec) {
        self->gone_ = true;
        self->drop_stream();
        return;
      }
      self->write_next();
    });
  }

  void close_after_writes(websocket::close_code code, const std::string& reason) {
    if (closing_) return;
    closing_ = true;
    close_code_ = code;
    close_reason_ = reason.substr(0, 120);  // a close reason must fit in a control frame
    write_next();
  }

  void fail(websocket::close_code code, const std::string& why) {
    if (closing_ || gone_) return;
    drop_stream();
    queue_text(Json{{"error", why}}.dump());
    close_after_writes(code, why);
  }

  struct Out {
    std::string data;
    bool binary;
    size_t frames;  // frames it carries (the send queue's limit counts them)
  };

  websocket::stream<beast::tcp_stream> ws_;
  Server::Impl& srv_;
  Loop& loop_;
  bool viewer_;
  beast::flat_buffer buf_;
  StreamHello hello_;
  bool accepted_ = false;  // the WebSocket handshake completed
  bool hello_done_ = false, ended_ = false, closing_ = false, close_sent_ = false, writing_ = false, gone_ = false;
  bool building_ = false, shutdown_pending_ = false, reserved_ = false;
  websocket::close_code close_code_ = websocket::close_code::normal;
  std::string close_reason_ = "end of stream";
  std::unique_ptr<engine::Stream> stream_;  // driven here: push in on_audio, next() right after
  engine::FrameLayout layout_;
  std::deque<Out> outq_;
  size_t queued_frames_ = 0;
  std::vector<float> scratch_;
  double start_s_ = 0;
  uint64_t samples_in_ = 0, throttled_blocks_ = 0, send_dropped_ = 0, frames_sent_ = 0;
};

}  // namespace

std::shared_ptr<WsSession> make_ws_session(tcp::socket socket, Server::Impl& server, Loop& loop, bool viewer) {
  return std::make_shared<StreamSession>(std::move(socket), server, loop, viewer);
}

}  // namespace speechface::io
