#include "loopback.h"

#include <jack/jack.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fcntl.h>
#include <limits>
#include <random>
#include <stdexcept>
#include <thread>

#include "engine/queue.h"

namespace speechface::io {
namespace {
void jack_silent(const char*) {}
void quiet_jack() {
  jack_set_error_function(&jack_silent);
  jack_set_info_function(&jack_silent);
}
constexpr double kPi = 3.14159265358979323846;
}  // namespace

// ------------------------------------------------------------------ the server
JackDummyServer::JackDummyServer(int rate_hz, int period_frames) {
  quiet_jack();
  name_ = "speechface-latency-" + std::to_string(getpid());
  log_ = "/tmp/" + name_ + ".jackd.log";
  const std::string rate = std::to_string(rate_hz), period = std::to_string(period_frames);
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("jack: cannot fork to start jackd");
  if (pid == 0) {
    const int fd = ::open(log_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      dup2(fd, 1);
      dup2(fd, 2);
    }
    setenv("JACK_NO_AUDIO_RESERVATION", "1", 1);
    execlp("jackd", "jackd", "-n", name_.c_str(), "--no-realtime", "-d", "dummy", "-r", rate.c_str(), "-p", period.c_str(),
           static_cast<char*>(nullptr));
    _exit(127);
  }
  pid_ = pid;
  if (const char* d = std::getenv("JACK_DEFAULT_SERVER")) {
    had_default_ = true;
    previous_default_ = d;
  }
  setenv("JACK_DEFAULT_SERVER", name_.c_str(), 1);
  for (int i = 0; i < 200; ++i) {  // up to 10 s for the server to answer a client
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      shutdown(/*keep_log=*/true);
      throw std::runtime_error("jack: jackd exited at start (is it installed? run scripts/ci/setup.sh); see " + log_);
    }
    jack_status_t st;
    if (jack_client_t* c = jack_client_open("speechface-probe", JackNoStartServer, &st)) {
      const bool ok = static_cast<int>(jack_get_sample_rate(c)) == rate_hz;
      jack_client_close(c);
      if (!ok) break;
      return;
    }
  }
  shutdown(/*keep_log=*/true);
  throw std::runtime_error("jack: the dummy server at " + rate + " Hz did not answer within 10 s; see " + log_);
}

JackDummyServer::~JackDummyServer() { shutdown(/*keep_log=*/false); }

void JackDummyServer::shutdown(bool keep_log) noexcept {
  if (pid_ > 0) {
    kill(pid_, SIGTERM);
    int status = 0;
    bool gone = false;
    for (int i = 0; i < 200 && !gone; ++i) {
      gone = waitpid(pid_, &status, WNOHANG) == pid_;
      if (!gone) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    if (!gone) {
      kill(pid_, SIGKILL);
      waitpid(pid_, &status, 0);
    }
    pid_ = -1;
  }
  if (!keep_log) std::remove(log_.c_str());
  if (had_default_) setenv("JACK_DEFAULT_SERVER", previous_default_.c_str(), 1);
  else unsetenv("JACK_DEFAULT_SERVER");
  had_default_ = false;
}

int jack_server_rate_hz() {
  quiet_jack();
  jack_status_t st;
  jack_client_t* c = jack_client_open("speechface-probe", JackNoStartServer, &st);
  if (!c) throw std::runtime_error("jack: no JACK server running (start one, or use --jack-dummy)");
  const int rate = static_cast<int>(jack_get_sample_rate(c));
  jack_client_close(c);
  return rate;
}

std::vector<std::string> jack_physical_playback_ports() {
  quiet_jack();
  jack_status_t st;
  jack_client_t* c = jack_client_open("speechface-probe", JackNoStartServer, &st);
  if (!c) throw std::runtime_error("jack: no JACK server running");
  std::vector<std::string> out;
  if (const char** ports = jack_get_ports(c, nullptr, JACK_DEFAULT_AUDIO_TYPE, JackPortIsPhysical | JackPortIsInput)) {
    for (const char** p = ports; *p; ++p) out.emplace_back(*p);
    jack_free(ports);
  }
  jack_client_close(c);
  return out;
}

// ------------------------------------------------------------------ the stimulus
BurstTrain make_burst_train(int rate_hz, int n_bursts, uint32_t seed, double lead_s, double burst_s, double gap_min_s,
                            double gap_max_s) {
  if (rate_hz < 8000 || n_bursts < 1 || burst_s < 0.02 || gap_min_s < burst_s || gap_max_s < gap_min_s)
    throw std::invalid_argument("burst train: bad settings");
  BurstTrain t;
  t.rate_hz = rate_hz;
  t.burst_s = burst_s;
  const int64_t n_burst = std::llround(burst_s * rate_hz), n_ramp = std::llround(0.002 * rate_hz);
  // One burst: 140 Hz harmonics up to 4 kHz at 1/k (-6 dB per octave), peak 0.3, raised-cosine ramps.
  std::vector<float> burst(static_cast<size_t>(n_burst));
  double peak = 0;
  std::vector<double> tmp(burst.size());
  int n_harmonics = 0;
  while (140.0 * (n_harmonics + 1) < std::min(4000.0, 0.45 * rate_hz)) ++n_harmonics;
  for (int64_t i = 0; i < n_burst; ++i) {
    double v = 0;
    for (int k = 1; k <= n_harmonics; ++k)  // Schroeder phases: a flat envelope within each pitch period
      v += std::sin(2 * kPi * 140.0 * k * i / rate_hz - kPi * k * (k - 1) / n_harmonics) / std::sqrt(k);
    const double ramp = i < n_ramp ? 0.5 - 0.5 * std::cos(kPi * (i + 0.5) / n_ramp)
                        : i >= n_burst - n_ramp ? 0.5 - 0.5 * std::cos(kPi * (n_burst - i - 0.5) / n_ramp) : 1.0;
    tmp[static_cast<size_t>(i)] = v * ramp;
    peak = std::max(peak, std::fabs(v * ramp));
  }
  for (size_t i = 0; i < burst.size(); ++i) burst[i] = static_cast<float>(0.3 * tmp[i] / peak);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> gap(gap_min_s, gap_max_s);
  int64_t start = std::llround(lead_s * rate_hz);
  for (int b = 0; b < n_bursts; ++b) {
    t.samples.resize(static_cast<size_t>(start), 0.0f);
    t.samples.insert(t.samples.end(), burst.begin(), burst.end());
    t.onsets.push_back(start + (5 * n_ramp + 4) / 8);  // the ramp's energy-equivalent step: 5/8 of it
    start += std::llround(gap(rng) * rate_hz);
  }
  t.samples.resize(t.samples.size() + static_cast<size_t>(rate_hz), 0.0f);  // one second of silence after
  return t;
}

// ------------------------------------------------------------------ the player
JackBurstPlayer::JackBurstPlayer(const std::string& name, BurstTrain train, const std::vector<std::string>& connect_to)
    : train_(std::move(train)), virtual_mic_(connect_to.empty()) {
  quiet_jack();
  jack_status_t status;
  client_ = jack_client_open(name.c_str(), JackNoStartServer, &status);
  if (!client_) throw std::runtime_error("jack: no JACK server running (start one, or use --jack-dummy)");
  rate_hz_ = static_cast<int>(jack_get_sample_rate(client_));
  if (rate_hz_ != train_.rate_hz) {
    jack_client_close(client_);
    throw std::runtime_error("jack: the server runs at " + std::to_string(rate_hz_) + " Hz, the bursts were made for " +
                             std::to_string(train_.rate_hz) + " Hz");
  }
  onset_s_.reset(new std::atomic<double>[train_.onsets.size()]);
  for (size_t i = 0; i < train_.onsets.size(); ++i) onset_s_[i].store(std::numeric_limits<double>::quiet_NaN());
  const unsigned long flags = JackPortIsOutput | (virtual_mic_ ? (JackPortIsPhysical | JackPortIsTerminal) : 0);
  port_ = jack_port_register(client_, "out", JACK_DEFAULT_AUDIO_TYPE, flags, 0);
  if (virtual_mic_)  // a capture device's latency: one period, as jackd's own capture ports report
    jack_set_latency_callback(client_, [](jack_latency_callback_mode_t mode, void* self) {
        auto* p = static_cast<JackBurstPlayer*>(self);
        if (mode != JackCaptureLatency) return;
        const jack_nframes_t period = jack_get_buffer_size(p->client_);
        jack_latency_range_t r{period, period};
        jack_port_set_latency_range(p->port_, JackCaptureLatency, &r);
      }, this);
  jack_set_process_callback(client_, &JackBurstPlayer::process, this);
  jack_set_xrun_callback(client_, &JackBurstPlayer::on_xrun, this);
  if (!port_ || jack_activate(client_) != 0) {
    jack_client_close(client_);
    throw std::runtime_error("jack: cannot register or activate client '" + name + "'");
  }
  for (const auto& dest : connect_to) {
    if (jack_connect(client_, jack_port_name(port_), dest.c_str()) != 0) {
      jack_client_close(client_);
      throw std::runtime_error("jack: cannot connect " + port_name() + " to '" + dest + "'");
    }
    if (jack_port_t* p = jack_port_by_name(client_, dest.c_str())) {
      jack_latency_range_t r{};
      jack_port_get_latency_range(p, JackPlaybackLatency, &r);
      playback_latency_s_ = std::max(playback_latency_s_, static_cast<double>(r.max) / rate_hz_);
    }
  }
}

JackBurstPlayer::~JackBurstPlayer() {
  if (client_) {
    jack_deactivate(client_);
    jack_client_close(client_);
  }
}

int JackBurstPlayer::period_frames() const { return static_cast<int>(jack_get_buffer_size(client_)); }
bool JackBurstPlayer::connected() const { return jack_port_connected(port_) > 0; }
std::string JackBurstPlayer::port_name() const { return port_ ? jack_port_name(port_) : "?"; }

std::vector<double> JackBurstPlayer::onset_times_s() const {
  std::vector<double> out;
  for (size_t i = 0; i < train_.onsets.size(); ++i) out.push_back(onset_s_[i].load());
  return out;
}

int JackBurstPlayer::on_xrun(void* self) noexcept {
  static_cast<JackBurstPlayer*>(self)->xruns_.fetch_add(1, std::memory_order_relaxed);
  return 0;
}

// Real-time: copy samples, stamp onsets (jack_frames_to_time reads the server's clock), no allocation.
int JackBurstPlayer::process(jack_nframes_t n, void* self) noexcept {
  auto* p = static_cast<JackBurstPlayer*>(self);
  auto* out = static_cast<float*>(jack_port_get_buffer(p->port_, n));
  if (!p->armed_.load(std::memory_order_relaxed) || p->done_.load(std::memory_order_relaxed)) {
    std::fill(out, out + n, 0.0f);
    return 0;
  }
  const jack_nframes_t cycle_start = jack_last_frame_time(p->client_);
  // Virtual microphone: the sound reached it one period before this cycle delivers it.
  const int64_t shift = p->virtual_mic_ ? -static_cast<int64_t>(n) : std::llround(p->playback_latency_s_ * p->rate_hz_);
  const auto size = static_cast<int64_t>(p->train_.samples.size());
  for (jack_nframes_t i = 0; i < n; ++i) {
    out[i] = p->pos_ < size ? p->train_.samples[static_cast<size_t>(p->pos_)] : 0.0f;
    if (p->next_burst_ < p->train_.onsets.size() && p->pos_ == p->train_.onsets[p->next_burst_]) {
      const auto frame = static_cast<jack_nframes_t>(static_cast<int64_t>(cycle_start) + i + shift);
      // JACK time -> steady clock: both read now (vDSO clocks, no syscall), the onset's age carried over.
      const double now_s = engine::steady_now_s();
      const double age_s = 1e-6 * static_cast<double>(static_cast<int64_t>(jack_get_time() - jack_frames_to_time(p->client_, frame)));
      p->onset_s_[p->next_burst_++].store(now_s - age_s);
    }
    ++p->pos_;
  }
  if (p->pos_ >= size) p->done_.store(true);
  return 0;
}

// ------------------------------------------------------------------ the measurement
double window_weight_past_onset(double tau_s, double window_s) {
  // Hamming w(u) = 0.54 + 0.46 cos(2 pi u / T), u in [-T/2, T/2]; the part u >= -tau lies in the burst.
  const double half = window_s / 2, from = std::clamp(-tau_s, -half, half);
  const auto integral = [&](double a) {  // int_a^{T/2} w(u)^2 du, closed form
    const double k = 2 * kPi / window_s;
    const auto F = [&](double u) {
      return 0.54 * 0.54 * u + 2 * 0.54 * 0.46 * std::sin(k * u) / k + 0.46 * 0.46 * (u / 2 + std::sin(2 * k * u) / (4 * k));
    };
    return F(half) - F(a);
  };
  return integral(from) / integral(-half);
}

namespace {
// tau (s) with window_weight_past_onset(tau) = fraction, by bisection (the function rises with tau).
double tau_for_fraction(double fraction, double window_s) {
  double lo = -window_s / 2, hi = window_s / 2;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (window_weight_past_onset(mid, window_s) < fraction ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}
}  // namespace

LatencyReport measure_burst_latency(const std::vector<double>& onsets, const std::vector<ProbeFrame>& frames,
                                    double window_s, double burst_s, double max_latency_s, double min_rise_db) {
  LatencyReport r;
  r.bursts = static_cast<int>(onsets.size());
  const auto emitted_after = [&](double t) {
    return std::upper_bound(frames.begin(), frames.end(), t, [](double v, const ProbeFrame& f) { return v < f.emit_s; });
  };
  for (const double t : onsets) {
    if (!std::isfinite(t)) continue;
    const auto first = emitted_after(t), last = emitted_after(t + max_latency_s + burst_s);
    if (first == last) continue;
    // Before: the frames emitted in the 0.25 s before the onset (the silence between bursts).
    std::vector<double> before;
    for (auto it = emitted_after(t - 0.25); it != first; ++it) before.push_back(it->energy_db);
    double plateau = -1e300;
    for (auto it = first; it != last; ++it) plateau = std::max(plateau, it->energy_db);
    double floor_db = plateau;
    if (!before.empty()) {
      std::nth_element(before.begin(), before.begin() + static_cast<long>(before.size() / 2), before.end());
      floor_db = before[before.size() / 2];
    }
    if (plateau - floor_db < min_rise_db) continue;
    const auto fraction = [&](const ProbeFrame& f) { return std::pow(10.0, (f.energy_db - plateau) / 10.0); };
    for (auto it = first; it != last; ++it) {
      if (fraction(*it) < 0.5) continue;  // the first frame whose centre has passed the onset
      // Of this frame and the one before, the one whose window straddles the onset most evenly says
      // best where its centre lies relative to the onset.
      auto use = it;
      if (it != frames.begin() && std::prev(it)->index == it->index - 1 &&
          std::fabs(fraction(*std::prev(it)) - 0.5) < std::fabs(fraction(*it) - 0.5))
        use = std::prev(it);
      const double past_onset_s = tau_for_fraction(std::clamp(fraction(*use), 0.0, 1.0), window_s);
      r.latency_ms.push_back(1000.0 * (use->emit_s - t - past_onset_s));
      break;
    }
  }
  r.detected = static_cast<int>(r.latency_ms.size());
  if (r.detected) {
    std::vector<double> s = r.latency_ms;
    std::sort(s.begin(), s.end());
    const auto rank = [&](double p) { return s[static_cast<size_t>(std::max(0.0, std::ceil(p * s.size()) - 1))]; };
    r.p50_ms = rank(0.50);
    r.p99_ms = rank(0.99);
    r.max_ms = s.back();
    r.min_ms = s.front();
  }
  return r;
}

}  // namespace speechface::io
