// The console's HTTP(S) and WebSocket server (Boost.Beast): the page's files, the log-in API, the
// console's WebSocket (/ws) and the Foxglove WebSocket protocol (/foxglove), on one port.
#pragma once

#include <memory>
#include <string>

#include "rehab/console/credentials.hpp"
#include "rehab/console/hub.hpp"

namespace rehab::console {

struct ServerOptions {
  std::string bind = "127.0.0.1";
  int port = 8080;                // 0: any free port
  std::string web_root;           // services/console/web
  std::string uplot_dist;         // .../node_modules/uplot/dist
  std::string tls_cert, tls_key;  // both or neither
  bool foxglove = false;
  int threads = 2;
};

class Server {
 public:
  Server(ServerOptions options, Hub& hub, Authenticator& auth, std::shared_ptr<spdlog::logger> log);
  ~Server();
  // Binds and starts serving on its own threads. Throws std::runtime_error naming the address.
  void start();
  int port() const;  // the port bound
  bool tls() const;
  void stop();

  struct Impl;  // the connections' shared state (server.cpp)

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace rehab::console
