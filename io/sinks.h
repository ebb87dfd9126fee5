// speechface io: where live face frames go. CSV (the same columns as `speechface synth`, then the
// controls), JSON lines, UDP datagrams (one JSON object each), OSC over UDP (liblo) and the VMC
// protocol (OSC blendshapes for avatar apps, liblo). Each implements engine::FrameSink; sinks run on
// the sink thread (or a pool worker), never on the audio or analysis thread.
#pragma once

#include <memory>
#include <string>

#include "engine/frame.h"

namespace speechface::io {

using engine::FaceFrame;
using engine::FrameLayout;
using engine::FrameSink;

struct SinkOptions {
  std::string vmc_names = "vrm0";  // vmc://: "vrm0" (A I U E O, the spec's default) | "vrm1" | "arkit"
};

// spec: "csv" | "jsonl" (stdout, or out_path if given) | "udp://host:port" | "osc://host:port" |
// "vmc://host[:port]" (port 39539, the avatar app's VMC receiver, when omitted). A file output is
// written atomically (temporary file renamed at finish()). Hosts are resolved here: an unresolvable
// one is an error naming it; an unreachable port is counted per datagram, never fatal.
std::unique_ptr<FrameSink> make_sink(const std::string& spec, const std::string& out_path, const SinkOptions& options = {});
inline constexpr int kVmcDefaultPort = 39539;

}  // namespace speechface::io
