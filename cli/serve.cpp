// `speechface serve`: the HTTP + WebSocket avatar-feed server and browser viewer (docs/PROTOCOL.md).
#include <algorithm>
#include <iostream>

#include "commands.h"
#include "serve/server.h"

namespace speechface::cli {
namespace {

struct ServeOptions {
  std::string listen = "127.0.0.1:8080", model;
  io::ServeConfig server;
  std::string controls_config;
};
int run_serve(ServeOptions opt) {
  const auto colon = opt.listen.rfind(':');
  if (colon == std::string::npos || colon == 0) throw std::invalid_argument("--listen must be host:port, got '" + opt.listen + "'");
  opt.server.host = opt.listen.substr(0, colon);
  if (opt.server.host.size() > 2 && opt.server.host.front() == '[' && opt.server.host.back() == ']')
    opt.server.host = opt.server.host.substr(1, opt.server.host.size() - 2);
  try {
    opt.server.port = std::stoi(opt.listen.substr(colon + 1));
  } catch (const std::exception&) {
    throw std::invalid_argument("--listen " + opt.listen + ": port must be a number");
  }
  if (opt.server.port < 0 || opt.server.port > 65535) throw std::invalid_argument("--listen " + opt.listen + ": port must be 0-65535");
  opt.server.stream.controls = controls_config(opt.controls_config, false);
  opt.server.model_name = opt.model.empty() ? "built-in (stem-pooled)" : opt.model;
  const auto& model = load_model_or_builtin(opt.model);
  install_signals();
  io::Server server(model, opt.server);
  std::cerr << "serve: listening on http://" << opt.listen.substr(0, colon) << ":" << server.port() << "/ (model "
            << opt.server.model_name << ", " << opt.server.threads << " threads (network + analysis), up to " << opt.server.max_streams
            << " streams" << (opt.server.token.empty() ? "" : ", token required") << ")" << std::endl;
  std::cerr << "serve: viewer files from " << server.web_dir() << std::endl;
  std::string origins;
  for (const auto& o : server.accepted_origins()) origins += (origins.empty() ? "" : " ") + o;
  if (origins == "*") std::cerr << "serve: WebSocket upgrades accepted from any origin" << std::endl;
  else std::cerr << "serve: WebSocket upgrades accepted with no Origin (native clients) or from " << origins << std::endl;
  if (std::count(opt.server.allow_origins.begin(), opt.server.allow_origins.end(), "*"))
    std::cerr << "serve: warning: --allow-origin '*': any web page the user visits can open this server's WebSockets" << std::endl;
  if (std::count(opt.server.allow_hosts.begin(), opt.server.allow_hosts.end(), "*"))
    std::cerr << "serve: warning: --allow-host '*': any Host is answered (DNS rebinding is not checked; right behind a proxy that sets Host)"
              << std::endl;
  const bool loopback = opt.server.host == "127.0.0.1" || opt.server.host == "::1" || opt.server.host == "localhost" ||
                        opt.server.host.rfind("127.", 0) == 0;
  if (!loopback && opt.server.token.empty())
    std::cerr << "serve: warning: listening on " << opt.server.host
              << " without --token: anyone who can reach the port can use it" << std::endl;
  server.run(&g_signal);
  std::cerr << "serve: stopped (signal " << g_signal.load() << "), streams drained" << std::endl;
  return 0;
}

}  // namespace

Subcommand add_serve(CLI::App& app) {
  auto f = std::make_shared<ServeOptions>();
  auto* serve = app.add_subcommand("serve", "HTTP + WebSocket avatar-feed server and browser viewer (docs/PROTOCOL.md)");
  serve->add_option("--listen", f->listen, "host:port to listen on (loopback by default; port 0 = any free)")->capture_default_str();
  serve->add_option("--model", f->model, "model file (default: the built-in model)");
  serve->add_option("--threads", f->server.threads, "threads, each with its own connections and their streams' analysis")->capture_default_str()->check(CLI::Range(1, 256));
  serve->add_option("--max-streams", f->server.max_streams, "streams at once (more: HTTP 503 / close 1013)")->capture_default_str()
      ->check(CLI::Range(1, 100000));
  serve->add_option("--allow-origin", f->server.allow_origins,
                    "also accept WebSocket upgrades from this browser Origin (e.g. https://app.example; repeatable; '*' = any)")
      ->allow_extra_args(false);
  serve->add_option("--allow-host", f->server.allow_hosts,
                    "also answer requests whose Host is this name (name or name:port; repeatable; '*' = any, behind a proxy)")
      ->allow_extra_args(false);
  serve->add_option("--token", f->server.token, "require 'Authorization: Bearer TOKEN' or ?token=TOKEN (not for /healthz)");
  serve->add_option("--web-dir", f->server.web_dir, "viewer files (default: installed share/speechface/web, else web/)");
  serve->add_option("--max-message-bytes", f->server.max_message_bytes, "largest WebSocket message (close 1009 above)")
      ->capture_default_str()->check(CLI::Range(1024, 64 << 20));
  serve->add_option("--max-candidates", f->server.stream.weighter.max_candidates, "softmax over the K nearest codewords")
      ->capture_default_str()->check(CLI::Range(0, 1 << 30));
  serve->add_option("--controls-config", f->controls_config, "JSON: per-control gain, smoothing_ms, rename");
  serve->add_option("--send-queue-frames", f->server.send_queue_frames, "frames waiting for a slow client; beyond: dropped, counted")
      ->capture_default_str()->check(CLI::Range(1, 100000));
  serve->add_option("--unready-s", f->server.unready_s,
                    "SIGTERM: first answer /healthz and new streams 503 for this long (a load balancer stops sending calls), then drain")
      ->capture_default_str()->check(CLI::Range(0.0, 600.0));
  serve->add_option("--drain-s", f->server.drain_s, "SIGTERM: how long open streams get to send their last frames and close")
      ->capture_default_str()->check(CLI::Range(0.0, 600.0));
  serve->add_flag("--mic", f->server.mic, "also serve the server's microphone at WS /frames?source=mic");
  serve->add_option("--backend", f->server.mic_backend, "--mic: portaudio | rtaudio")->capture_default_str();
  serve->add_option("--device", f->server.mic_device, "--mic: input device name or index");

  return {serve, [f] { return run_serve(*f); }};
}

}  // namespace speechface::cli
