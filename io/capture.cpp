#include "capture.h"

#include <portaudio.h>
#include <rtaudio/RtAudio.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <stdexcept>

#include "platform.h"


namespace speechface::io {
using engine::steady_now_s;
namespace {

using platform::QuietStderr;
using platform::route_audio_library_messages;

struct PaSession {
  PaSession() {
    route_audio_library_messages();
    QuietStderr q;  // libjack's probing prints to stderr directly
    err = Pa_Initialize();
  }
  ~PaSession() {
    if (err == paNoError) Pa_Terminate();
  }
  PaError err;
};

bool is_number(const std::string& s) {
  return !s.empty() && s.find_first_not_of("0123456789") == std::string::npos;
}

std::string joined(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s.empty() ? "none" : s;
}

int pick_device(const std::vector<DeviceInfo>& devices, const std::string& want, int default_index,
                const std::string& backend, const std::vector<std::string>& apis) {
  if (want.empty()) {
    if (default_index >= 0) return default_index;
    for (const auto& d : devices)
      if (d.max_input_channels > 0) return d.index;
    throw std::runtime_error(backend + ": no input device on its host APIs (" + joined(apis) + ")" +
                             platform::audio_library_hint() + ": " + platform::audio_setup_hint());
  }
  if (is_number(want)) {
    const int idx = std::stoi(want);
    for (const auto& d : devices)
      if (d.index == idx) {
        if (d.max_input_channels < 1) throw std::runtime_error(backend + ": device " + want + " '" + d.name + "' has no inputs");
        return idx;
      }
    throw std::runtime_error(backend + ": no device with index " + want + " (use --list-devices)");
  }
  // As --list-devices shows them, "name (host API)", then the name alone, then a part of either: Windows
  // lists one microphone once per host API ("In: default (MME)", "In: default (Windows DirectSound)").
  const auto shown = [](const DeviceInfo& d) { return d.name + " (" + d.host_api + ")"; };
  for (const auto& d : devices)
    if (shown(d) == want && d.max_input_channels > 0) return d.index;
  for (const auto& d : devices)
    if (d.name == want && d.max_input_channels > 0) return d.index;
  for (const auto& d : devices)
    if (shown(d).find(want) != std::string::npos && d.max_input_channels > 0) return d.index;
  throw std::runtime_error(backend + ": no input device named '" + want + "' (use --list-devices)");
}

// ---------------------------------------------------------------- PortAudio
// Pa_Initialize'd: each host API PortAudio found, with its device count.
std::vector<std::string> pa_host_apis() {
  std::vector<std::string> out;
  for (PaHostApiIndex i = 0; i < Pa_GetHostApiCount(); ++i)
    if (const PaHostApiInfo* h = Pa_GetHostApiInfo(i)) out.push_back(std::string(h->name) + " (" + std::to_string(h->deviceCount) + " devices)");
  return out;
}
std::vector<std::string> rt_host_apis() {  // the APIs this RtAudio was compiled with
  std::vector<RtAudio::Api> apis;
  RtAudio::getCompiledApi(apis);
  std::vector<std::string> out;
  for (RtAudio::Api a : apis)
    if (a != RtAudio::RTAUDIO_DUMMY) out.push_back(RtAudio::getApiDisplayName(a));
  return out;
}

class PortAudioSource final : public Source {
 public:
  PortAudioSource(const CaptureConfig& cfg, BlockQueue& queue) : queue_(queue) {
    if (session_.err != paNoError) throw std::runtime_error(std::string("portaudio: ") + Pa_GetErrorText(session_.err));
    std::vector<DeviceInfo> devices;
    for (int i = 0; i < Pa_GetDeviceCount(); ++i) {
      const PaDeviceInfo* di = Pa_GetDeviceInfo(i);
      devices.push_back({i, di->name, Pa_GetHostApiInfo(di->hostApi)->name, di->maxInputChannels, di->defaultSampleRate});
    }
    const int idx = pick_device(devices, cfg.device, Pa_GetDefaultInputDevice() >= 0 && cfg.device.empty() ? Pa_GetDefaultInputDevice() : -1, "portaudio",
                                pa_host_apis());
    const PaDeviceInfo* di = Pa_GetDeviceInfo(idx);
    name_ = std::string(di->name) + " (" + Pa_GetHostApiInfo(di->hostApi)->name + ")";
    rate_ = cfg.rate_hz > 0 ? cfg.rate_hz : di->defaultSampleRate;
    channels_ = 1;
    PaStreamParameters in{};
    in.device = idx;
    in.channelCount = channels_;
    in.sampleFormat = paFloat32;
    in.suggestedLatency = di->defaultLowInputLatency;
    PaError e = Pa_OpenStream(&stream_, &in, nullptr, rate_, static_cast<unsigned long>(cfg.block_frames), paClipOff,
                              &PortAudioSource::callback, this);
    if (e != paNoError)
      throw std::runtime_error("portaudio: cannot open '" + std::string(di->name) + "' at " + std::to_string(rate_) +
                               " Hz: " + Pa_GetErrorText(e));
    const PaStreamInfo* si = Pa_GetStreamInfo(stream_);
    // Device buffer plus what the host API reports (JACK's report can be garbage: capped at 0.5 s).
    // Through JACK, audio arrives a JACK period at a time (PortAudio reports 0 for it), so the buffer
    // is the larger of our block and the server's period (measured from outside: `speechface latency`).
    const double reported = si ? si->inputLatency : 0.0;
    int buffer_frames = cfg.block_frames;
    if (Pa_GetHostApiInfo(di->hostApi)->type == paJACK) buffer_frames = std::max(buffer_frames, platform::jack_period_frames());
    latency_ = buffer_frames / rate_ + ((std::isfinite(reported) && reported > 0 && reported < 0.5) ? reported : 0.0);
  }
  ~PortAudioSource() override {
    stop();
    if (abandoned_) session_.err = paNotInitialized;  // skip Pa_Terminate on a dead server
  }
  void abandon() noexcept override { abandoned_ = true; }
  void start() override {
    const PaError e = Pa_StartStream(stream_);
    if (e != paNoError) throw std::runtime_error("portaudio: cannot start '" + name_ + "': " + Pa_GetErrorText(e));
    running_ = true;
  }
  void stop() noexcept override {
    if (!stream_) return;
    if (abandoned_) {
      stream_ = nullptr;
      running_ = false;
      return;
    }
    if (running_) Pa_AbortStream(stream_);
    Pa_CloseStream(stream_);
    stream_ = nullptr;
    running_ = false;
  }
  double rate_hz() const override { return rate_; }
  double buffer_latency_s() const override { return latency_; }
  bool finished() const override { return false; }
  std::string error() const override {
    if (running_ && stream_ && Pa_IsStreamActive(stream_) != 1) return "portaudio: stream on '" + name_ + "' stopped (device gone?)";
    return "";
  }
  std::string description() const override { return "portaudio: " + name_; }

 private:
  // Real-time: copy and return.
  // The capture stamp is the ADC time of the buffer's newest sample: PortAudio's inputBufferAdcTime
  // (the first sample's, in the stream's own time base) taken relative to its currentTime and so
  // mapped onto the steady clock. A backend that gives none (zeros, or an age over a second) falls
  // back to the callback's arrival time, counted.
  static int callback(const void* input, void*, unsigned long frames, const PaStreamCallbackTimeInfo* time,
                      PaStreamCallbackFlags flags, void* user) noexcept {
    auto* self = static_cast<PortAudioSource*>(user);
    if (flags & paInputOverflow) self->queue_.n_xruns.fetch_add(1, std::memory_order_relaxed);
    const double now = steady_now_s();
    double stamp = now;
    if (time && (time->inputBufferAdcTime != 0 || time->currentTime != 0)) {
      const double first_age_s = time->currentTime - time->inputBufferAdcTime;
      if (std::isfinite(first_age_s) && first_age_s > -1.0 && first_age_s < 1.0) {
        stamp = now - first_age_s + static_cast<double>(frames - 1) / self->rate_;
        self->adc_blocks_.fetch_add(1, std::memory_order_relaxed);
      } else {
        self->callback_blocks_.fetch_add(1, std::memory_order_relaxed);
      }
    } else {
      self->callback_blocks_.fetch_add(1, std::memory_order_relaxed);
    }
    self->queue_.push(static_cast<const float*>(input), static_cast<uint32_t>(frames), self->channels_, stamp);
    return paContinue;
  }
  std::atomic<uint64_t> adc_blocks_{0}, callback_blocks_{0};

 public:
  std::string capture_stamps() const override {
    return adc_blocks_.load() > 0 && callback_blocks_.load() == 0 ? "adc" : "callback";
  }

 private:
  PaSession session_;
  BlockQueue& queue_;
  PaStream* stream_ = nullptr;
  std::string name_;
  double rate_ = 0, latency_ = 0;
  int channels_ = 1;
  bool running_ = false, abandoned_ = false;
};

// ---------------------------------------------------------------- RtAudio
// An RtAudio on the first compiled API that has devices, made API by API with warnings off: the
// default constructor probes every API and prints its failures (e.g. PulseAudio not running)
// before showWarnings(false) can be called.
std::unique_ptr<RtAudio> open_rtaudio() {
  route_audio_library_messages();
  std::vector<RtAudio::Api> apis;
  RtAudio::getCompiledApi(apis);
  std::unique_ptr<RtAudio> first;
  for (RtAudio::Api api : apis) {
    if (api == RtAudio::RTAUDIO_DUMMY) continue;
    QuietStderr q;  // libjack / libpulse print connection failures themselves
    auto rt = std::make_unique<RtAudio>(api);
    rt->showWarnings(false);
    if (rt->getDeviceCount() > 0) return rt;
    if (!first) first = std::move(rt);
  }
  if (!first) first = std::make_unique<RtAudio>(RtAudio::RTAUDIO_DUMMY);
  first->showWarnings(false);
  return first;
}

std::atomic<int> g_rtaudio_errors{0};
// RtAudio objects abandoned on dead devices (see ~RtAudioSource): all kept reachable, and bounded:
// past kMaxAbandoned a new RtAudio capture is refused rather than leaking without limit.
constexpr size_t kMaxAbandoned = 8;
std::mutex g_abandoned_mu;
// Never destroyed (their destructors would hang at exit too); reachable through this pointer.
std::vector<RtAudio*>* const g_abandoned_rtaudio = new std::vector<RtAudio*>();
std::mutex g_rtaudio_error_mu;
std::string g_rtaudio_last_error;  // RtAudio's own words for the last error, for the stream's error()
void rtaudio_error_callback(RtAudioError::Type type, const std::string& text) {
  if (type == RtAudioError::WARNING || type == RtAudioError::DEBUG_WARNING) return;
  {
    std::lock_guard<std::mutex> l(g_rtaudio_error_mu);  // RtAudio's stream thread, not the audio callback
    g_rtaudio_last_error = text;
  }
  g_rtaudio_errors.fetch_add(1);
}
std::string rtaudio_last_error() {
  std::lock_guard<std::mutex> l(g_rtaudio_error_mu);
  return g_rtaudio_last_error.empty() ? std::string() : ": " + g_rtaudio_last_error;
}

class RtAudioSource final : public Source {
 public:
  RtAudioSource(const CaptureConfig& cfg, BlockQueue& queue) : queue_(queue) {
    {
      std::lock_guard<std::mutex> l(g_abandoned_mu);
      if (g_abandoned_rtaudio->size() >= kMaxAbandoned)
        throw std::runtime_error("rtaudio: " + std::to_string(kMaxAbandoned) +
                                 " streams were abandoned on dead devices in this process; restart it to capture again");
    }
    try {
      rt_ = open_rtaudio();
      std::vector<DeviceInfo> devices;
      const unsigned n = rt_->getDeviceCount();
      for (unsigned i = 0; i < n; ++i) {
        const auto di = rt_->getDeviceInfo(i);
        if (!di.probed) continue;
        devices.push_back({static_cast<int>(i), di.name, RtAudio::getApiName(rt_->getCurrentApi()),
                           static_cast<int>(di.inputChannels), static_cast<double>(di.preferredSampleRate)});
      }
      const unsigned def = n ? rt_->getDefaultInputDevice() : 0;
      const int idx = pick_device(devices, cfg.device, cfg.device.empty() && def < n && rt_->getDeviceInfo(def).inputChannels ? static_cast<int>(def) : -1,
                                  "rtaudio", rt_host_apis());
      const auto di = rt_->getDeviceInfo(static_cast<unsigned>(idx));
      name_ = di.name + " (" + RtAudio::getApiName(rt_->getCurrentApi()) + ")";
      rate_ = cfg.rate_hz > 0 ? cfg.rate_hz : (di.preferredSampleRate ? di.preferredSampleRate : 16000);
      RtAudio::StreamParameters in;
      in.deviceId = static_cast<unsigned>(idx);
      in.nChannels = 1;
      in.firstChannel = 0;
      unsigned frames = static_cast<unsigned>(cfg.block_frames);
      RtAudio::StreamOptions opts;
      opts.streamName = "speechface";
      rt_->openStream(nullptr, &in, RTAUDIO_FLOAT32, static_cast<unsigned>(rate_), &frames, &RtAudioSource::callback, this,
                      &opts, &rtaudio_error_callback);
      latency_ = frames / rate_ + rt_->getStreamLatency() / rate_;
    } catch (const RtAudioError& e) {
      throw std::runtime_error("rtaudio: " + e.getMessage());
    }
    errors_at_open_ = g_rtaudio_errors.load();
  }
  ~RtAudioSource() override {
    stop();
    // RtAudio's destructor closes the stream, which hangs on a dead server: skip it, and keep the
    // object reachable (an intended leak of one object per dead device, bounded by kMaxAbandoned).
    if (abandoned_) {
      std::lock_guard<std::mutex> l(g_abandoned_mu);
      g_abandoned_rtaudio->push_back(rt_.release());
    }
  }
  void abandon() noexcept override { abandoned_ = true; }
  void start() override {
    try {
      rt_->startStream();
    } catch (const RtAudioError& e) {
      throw std::runtime_error("rtaudio: cannot start '" + name_ + "': " + e.getMessage());
    }
    running_ = true;
  }
  void stop() noexcept override {
    if (!rt_ || abandoned_) return;
    try {
      if (rt_->isStreamRunning()) rt_->abortStream();
      if (rt_->isStreamOpen()) rt_->closeStream();
    } catch (...) {
    }
    running_ = false;
  }
  double rate_hz() const override { return rate_; }
  double buffer_latency_s() const override { return latency_; }
  bool finished() const override { return false; }
  std::string error() const override {
    if (g_rtaudio_errors.load() != errors_at_open_) return "rtaudio: stream on '" + name_ + "' failed (device gone?)" + rtaudio_last_error();
    if (running_ && !rt_->isStreamRunning()) return "rtaudio: stream on '" + name_ + "' stopped (device gone?)" + rtaudio_last_error();
    return "";
  }
  std::string description() const override { return "rtaudio: " + name_; }

 private:
  static int callback(void*, void* input, unsigned int frames, double, RtAudioStreamStatus status, void* user) noexcept {
    auto* self = static_cast<RtAudioSource*>(user);
    if (status & RTAUDIO_INPUT_OVERFLOW) self->queue_.n_xruns.fetch_add(1, std::memory_order_relaxed);
    self->queue_.push(static_cast<const float*>(input), frames, 1, steady_now_s());
    return 0;
  }
  BlockQueue& queue_;
  std::unique_ptr<RtAudio> rt_;
  std::string name_;
  double rate_ = 0, latency_ = 0;
  bool running_ = false, abandoned_ = false;
  int errors_at_open_ = 0;
};

}  // namespace

Backend parse_backend(const std::string& name) {
  if (name == "portaudio") return Backend::kPortAudio;
  if (name == "rtaudio") return Backend::kRtAudio;
  throw std::invalid_argument("--backend must be portaudio or rtaudio, got '" + name + "'");
}

std::vector<DeviceInfo> list_devices(Backend backend) {
  std::vector<DeviceInfo> out;
  if (backend == Backend::kPortAudio) {
    PaSession s;
    if (s.err != paNoError) throw std::runtime_error(std::string("portaudio: ") + Pa_GetErrorText(s.err));
    for (int i = 0; i < Pa_GetDeviceCount(); ++i) {
      const PaDeviceInfo* di = Pa_GetDeviceInfo(i);
      out.push_back({i, di->name, Pa_GetHostApiInfo(di->hostApi)->name, di->maxInputChannels, di->defaultSampleRate});
    }
  } else {
    try {
      auto rt = open_rtaudio();
      QuietStderr q;
      for (unsigned i = 0; i < rt->getDeviceCount(); ++i) {
        const auto di = rt->getDeviceInfo(i);
        if (di.probed)
          out.push_back({static_cast<int>(i), di.name, RtAudio::getApiName(rt->getCurrentApi()), static_cast<int>(di.inputChannels),
                         static_cast<double>(di.preferredSampleRate)});
      }
    } catch (const RtAudioError& e) {
      throw std::runtime_error("rtaudio: " + e.getMessage());
    }
  }
  return out;
}

std::vector<std::string> host_apis(Backend backend) {
  if (backend == Backend::kRtAudio) return rt_host_apis();
  PaSession s;
  if (s.err != paNoError) throw std::runtime_error(std::string("portaudio: ") + Pa_GetErrorText(s.err));
  return pa_host_apis();
}

std::unique_ptr<Source> open_capture(const CaptureConfig& config, BlockQueue& queue) {
  if (config.block_frames < 16 || config.block_frames > 8192)
    throw std::invalid_argument("--block must be in 16..8192 frames");
  if (config.backend == Backend::kPortAudio) return std::make_unique<PortAudioSource>(config, queue);
  return std::make_unique<RtAudioSource>(config, queue);
}

}  // namespace speechface::io
