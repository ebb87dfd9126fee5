// speechface io: latency measured from outside the engine, through a real audio server (JACK).
//
//   - JackDummyServer: a JACK server of our own (dummy backend: headless, paced by a timer);
//   - a train of speech-like tone bursts at random intervals;
//   - JackBurstPlayer: a JACK client that plays the train into its port and notes each burst's onset
//     in the JACK clock (jack_frames_to_time), mapped onto the engine's steady clock (CLOCK_MONOTONIC)
//     by reading both clocks together at each onset: jackd2 keeps its time in CLOCK_MONOTONIC_RAW,
//     which stands a drifting offset away from CLOCK_MONOTONIC;
//   - measure_burst_latency: onset times + the engine's frames (emit time, energy) -> one latency per
//     burst: the emit time of the first frame whose pose centre has reached the onset, minus the onset.
//
// The pose-centre rule: a frame's energy is measured on a Hamming window (30 ms) centred on its pose
// time. A frame whose centre lies tau past a burst's onset has the share F(tau) of its window's
// weight (sum of w^2) in the burst, so its energy is the burst's plateau times F(tau): half (-3 dB) at
// the onset. Of the first frame at or above plateau - 3 dB and the one before it, the one nearer -3 dB
// gives tau = F^-1(energy / plateau), "the pose's own offset" from the onset, which is subtracted from
// its emit time. What remains is how late the mouth moves: the audio at the onset -> the pose showing
// it leaves the engine (the same span the engine's own capture-to-emit latency measures from inside).
#pragma once

#include <jack/types.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace speechface::io {

// jackd -n NAME -d dummy -r RATE -p PERIOD, started in the constructor (which returns once the server
// answers a client, or throws naming jackd's log), stopped in the destructor. While it lives, this
// process's JACK_DEFAULT_SERVER names it, so PortAudio and RtAudio reach it. Stop clients first.
class JackDummyServer {
 public:
  JackDummyServer(int rate_hz, int period_frames);
  ~JackDummyServer();
  JackDummyServer(const JackDummyServer&) = delete;
  JackDummyServer& operator=(const JackDummyServer&) = delete;
  const std::string& name() const { return name_; }

 private:
  void shutdown(bool keep_log) noexcept;
  std::string name_, log_, previous_default_;
  bool had_default_ = false;
  int pid_ = -1;
};

// The running server's rate (throws when no JACK server answers), and its physical playback ports
// (where an acoustic loopback's speaker is).
int jack_server_rate_hz();
std::vector<std::string> jack_physical_playback_ports();

struct BurstTrain {
  int rate_hz = 0;
  std::vector<float> samples;
  std::vector<int64_t> onsets;  // sample index of each burst's onset (5/8 into its attack ramp: where a step of equal energy would be)
  double burst_s = 0;
};
// n bursts of burst_s (a 140 Hz harmonic complex, -6 dB per octave, 2 ms raised-cosine ramps) after
// lead_s of silence, at intervals drawn uniformly from [gap_min_s, gap_max_s] (seeded: reproducible).
BurstTrain make_burst_train(int rate_hz, int n_bursts, uint32_t seed, double lead_s = 1.0, double burst_s = 0.12,
                            double gap_min_s = 0.4, double gap_max_s = 0.8);

// A JACK client "name" with one output port "out" that plays a BurstTrain once armed.
//   connect_to empty: the port is a virtual microphone (flagged physical + terminal, as a capture
//     device is, with one period of capture latency, as jackd's own capture ports report); the engine
//     captures it as the device named `name`. Onset time = JACK time of the onset sample minus that
//     capture latency (when the sound reached the emulated microphone).
//   connect_to given (e.g. system:playback_1 for an acoustic loopback): the port is connected there,
//     and the onset time = JACK time of the sample plus the playback port's reported latency.
class JackBurstPlayer {
 public:
  JackBurstPlayer(const std::string& name, BurstTrain train, const std::vector<std::string>& connect_to);
  ~JackBurstPlayer();
  JackBurstPlayer(const JackBurstPlayer&) = delete;
  JackBurstPlayer& operator=(const JackBurstPlayer&) = delete;
  int rate_hz() const { return rate_hz_; }
  int period_frames() const;
  bool connected() const;          // something reads the port (the engine, or the playback port)
  void arm() { armed_.store(true); }  // play from the next cycle on
  bool done() const { return done_.load(); }
  // The onsets played so far, CLOCK_MONOTONIC seconds; NaN for bursts not yet played.
  std::vector<double> onset_times_s() const;
  uint64_t xruns() const { return xruns_.load(); }
  std::string port_name() const;
  const BurstTrain& train() const { return train_; }

 private:
  static int process(jack_nframes_t n, void* self) noexcept;
  static int on_xrun(void* self) noexcept;
  jack_client_t* client_ = nullptr;
  jack_port_t* port_ = nullptr;
  BurstTrain train_;
  int rate_hz_ = 0;
  bool virtual_mic_ = true;
  double playback_latency_s_ = 0;
  std::unique_ptr<std::atomic<double>[]> onset_s_;  // per burst, steady clock; NaN until played
  size_t next_burst_ = 0;
  int64_t pos_ = 0;
  std::atomic<bool> armed_{false}, done_{false};
  std::atomic<uint64_t> xruns_{0};
};

struct ProbeFrame {
  int64_t index = 0;    // pose index (60 Hz)
  double emit_s = 0;    // steady clock when the sink took it
  double energy_db = 0; // the frame's analysis energy
};

struct LatencyReport {
  int bursts = 0, detected = 0;
  std::vector<double> latency_ms;  // one per detected burst, in burst order
  double p50_ms = 0, p99_ms = 0, max_ms = 0, min_ms = 0;
};
// frames in emit order; onsets in the same clock (NaN: not played, counted as undetected). A burst is
// detected when the frames after its onset rise at least min_rise_db above the frames before it,
// within max_latency_s.
// F(tau): the share of a Hamming window's weight (w^2) past a step when its centre is tau_s past it.
double window_weight_past_onset(double tau_s, double window_s);
LatencyReport measure_burst_latency(const std::vector<double>& onsets_s, const std::vector<ProbeFrame>& frames,
                                    double window_s, double burst_s, double max_latency_s = 0.4,
                                    double min_rise_db = 20.0);

}  // namespace speechface::io
