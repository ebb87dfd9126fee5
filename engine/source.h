// speechface engine: where a live stream's audio comes from. The edge (io: PortAudio, RtAudio,
// file playback; the server's sockets) implements Source and pushes blocks into the pipeline's
// BlockQueue from one thread (an audio callback or its own thread); the core never opens a device.
#pragma once

#include <string>

namespace speechface::engine {

class Source {
 public:
  virtual ~Source() = default;
  virtual void start() = 0;
  virtual void stop() noexcept = 0;   // idempotent; streams closed, threads joined
  virtual double rate_hz() const = 0;
  virtual double buffer_latency_s() const = 0;  // device buffer + reported input latency
  virtual bool finished() const = 0;            // file source reached its end
  // Non-empty when the device failed (vanished, stopped delivering); safe to poll.
  virtual std::string error() const = 0;
  virtual std::string description() const = 0;
  // What the blocks' capture times are: "adc" (the backend's ADC time of each buffer, mapped to the
  // steady clock) or "callback" (when the callback arrived; the device buffer is then only in the
  // latency budget, not in the measured latency).
  virtual std::string capture_stamps() const { return "callback"; }
  // After a device failure: stop() must not call into the backend (PortAudio and RtAudio can block
  // forever closing a stream whose JACK server died). The process is expected to exit soon after.
  virtual void abandon() noexcept {}
};

}  // namespace speechface::engine
