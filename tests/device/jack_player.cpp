// A microphone for tests: a JACK client that plays a WAV (at the server's rate) into its output
// port "out". It waits until something connects to the port, plays `lead_s` of silence, the file,
// then one second of silence, and exits. Its last line counts the xruns the server reported while it
// ran ("jack_player: played N samples (L lead), X xruns"): a test can tell a period the server
// reported late (this client, --no-realtime on a loaded machine) from audio lost downstream.
//   jack_player FILE.wav CLIENT_NAME [lead_s]
#include <jack/jack.h>
#include <sndfile.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <vector>

namespace {
jack_port_t* g_port = nullptr;
std::vector<float> g_samples;
std::atomic<size_t> g_pos{0};
std::atomic<bool> g_playing{false};
std::atomic<int> g_xruns{0};

int on_xrun(void*) {
  g_xruns.fetch_add(1);
  return 0;
}

int process(jack_nframes_t n, void*) {
  auto* out = static_cast<float*>(jack_port_get_buffer(g_port, n));
  size_t pos = g_pos.load();
  for (jack_nframes_t i = 0; i < n; ++i) out[i] = (g_playing && pos < g_samples.size()) ? g_samples[pos++] : 0.0f;
  if (g_playing) g_pos.store(pos);
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: jack_player FILE.wav CLIENT_NAME [lead_s]\n");
    return 2;
  }
  const double lead_s = argc > 3 ? std::atof(argv[3]) : 0.25;
  SF_INFO info{};
  SNDFILE* sf = sf_open(argv[1], SFM_READ, &info);
  if (!sf) {
    std::fprintf(stderr, "jack_player: %s: %s\n", argv[1], sf_strerror(nullptr));
    return 1;
  }
  std::vector<float> buf(static_cast<size_t>(info.frames) * info.channels);
  sf_readf_float(sf, buf.data(), info.frames);
  sf_close(sf);
  jack_status_t status;
  jack_client_t* client = jack_client_open(argv[2], JackNoStartServer, &status);
  if (!client) {
    std::fprintf(stderr, "jack_player: no JACK server (status 0x%x)\n", status);
    return 1;
  }
  const jack_nframes_t rate = jack_get_sample_rate(client);
  if (static_cast<int>(rate) != info.samplerate) {
    std::fprintf(stderr, "jack_player: %s is %d Hz, server runs at %u Hz\n", argv[1], info.samplerate, rate);
    return 1;
  }
  const size_t lead = static_cast<size_t>(lead_s * rate);
  g_samples.assign(lead, 0.0f);
  for (sf_count_t i = 0; i < info.frames; ++i) g_samples.push_back(buf[static_cast<size_t>(i) * info.channels]);
  g_samples.resize(g_samples.size() + rate, 0.0f);
  g_port = jack_port_register(client, "out", JACK_DEFAULT_AUDIO_TYPE, JackPortIsOutput | JackPortIsPhysical | JackPortIsTerminal, 0);
  jack_set_process_callback(client, process, nullptr);
  jack_set_xrun_callback(client, on_xrun, nullptr);
  if (!g_port || jack_activate(client) != 0) {
    std::fprintf(stderr, "jack_player: cannot register/activate\n");
    return 1;
  }
  for (int i = 0; i < 3000 && jack_port_connected(g_port) == 0; ++i) usleep(10000);  // up to 30 s
  if (jack_port_connected(g_port) == 0) {
    std::fprintf(stderr, "jack_player: nobody connected\n");
    return 1;
  }
  g_playing = true;
  while (g_pos.load() < g_samples.size()) usleep(10000);
  std::fprintf(stderr, "jack_player: played %zu samples (%zu lead), %d xruns\n", g_samples.size(), lead, g_xruns.load());
  jack_deactivate(client);
  jack_client_close(client);
  return 0;
}
