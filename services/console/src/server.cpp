#include "rehab/console/server.hpp"

#include <boost/asio.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>
#include <boost/beast/websocket.hpp>
#include <boost/beast/websocket/ssl.hpp>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>
#include <type_traits>

namespace rehab::console {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
namespace ssl = net::ssl;
using tcp = net::ip::tcp;
using PlainStream = beast::tcp_stream;
using TlsStream = beast::ssl_stream<beast::tcp_stream>;
using Request = http::request<http::string_body>;
using Response = http::response<http::string_body>;

namespace {

const char* kCookie = "rehab_console";

std::string mime_of(const std::string& path) {
  const auto ext = std::filesystem::path(path).extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json") return "application/json";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".png") return "image/png";
  if (ext == ".ico") return "image/x-icon";
  return "application/octet-stream";
}

// A file under `root` named by a request path's remainder: only [A-Za-z0-9._-/], no "..", no
// leading "/"; "" when it is not one.
std::string file_under(const std::string& root, const std::string& rest) {
  if (root.empty() || rest.empty() || rest.size() > 200 || rest.front() == '/' ||
      rest.find("..") != std::string::npos)
    return "";
  for (const char c : rest) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-' ||
          c == '/'))
      return "";
  }
  const auto p = std::filesystem::path(root) / rest;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(p, ec)) return "";
  return p.string();
}

std::string cookie_token(const Request& req) {
  const auto it = req.find(http::field::cookie);
  if (it == req.end()) return "";
  const std::string header(it->value());
  const std::string key = std::string(kCookie) + "=";
  std::size_t at = 0;
  while (at < header.size()) {
    while (at < header.size() && (header[at] == ' ' || header[at] == ';')) ++at;
    if (header.compare(at, key.size(), key) == 0) {
      const auto end = header.find(';', at);
      return header.substr(at + key.size(),
                           end == std::string::npos ? std::string::npos : end - at - key.size());
    }
    const auto next = header.find(';', at);
    if (next == std::string::npos) break;
    at = next + 1;
  }
  return "";
}

std::string query_token(const std::string& target) {
  const auto q = target.find('?');
  if (q == std::string::npos) return "";
  std::string query = target.substr(q + 1);
  std::size_t at = 0;
  while (at <= query.size()) {
    const auto end = query.find('&', at);
    const auto part = query.substr(at, end == std::string::npos ? std::string::npos : end - at);
    if (part.rfind("token=", 0) == 0) return part.substr(6);
    if (end == std::string::npos) break;
    at = end + 1;
  }
  return "";
}

std::string path_of(const std::string& target) { return target.substr(0, target.find('?')); }

}  // namespace

struct Server::Impl {
  ServerOptions opt;
  Hub& hub;
  Authenticator& auth;
  std::shared_ptr<spdlog::logger> log;
  net::io_context ioc;
  std::unique_ptr<ssl::context> tls;
  tcp::acceptor acceptor{ioc};
  std::vector<std::thread> threads;
  int bound_port = 0;

  Impl(ServerOptions o, Hub& h, Authenticator& a, std::shared_ptr<spdlog::logger> l)
      : opt(std::move(o)), hub(h), auth(a), log(std::move(l)), ioc(opt.threads) {}

  std::optional<LoginSession> session_of(const Request& req) {
    auto token = cookie_token(req);
    if (token.empty()) token = query_token(std::string(req.target()));
    if (token.empty()) return std::nullopt;
    return auth.session(token, std::chrono::steady_clock::now());
  }

  Response json_response(const Request& req, http::status status, const nlohmann::json& body) {
    Response res{status, req.version()};
    res.set(http::field::content_type, "application/json");
    res.set(http::field::cache_control, "no-store");
    res.body() = body.dump();
    return res;
  }

  void secure_headers(Response& res) {
    res.set(http::field::server, "hybrid-rehab console");
    res.set("X-Content-Type-Options", "nosniff");
    res.set("X-Frame-Options", "DENY");
    res.set("Referrer-Policy", "no-referrer");
    res.set("Content-Security-Policy",
            "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src "
            "'self' data:; "
            "connect-src 'self' ws: wss:; frame-ancestors 'none'");
    if (tls) res.set("Strict-Transport-Security", "max-age=31536000");
  }

  nlohmann::json me(const LoginSession& s) {
    return {{"user", s.user},
            {"role", role_name(s.role)},
            {"beds", s.beds},
            {"can_command", s.role == Role::kTherapist && hub.may_command() && !hub.all_beds() &&
                                (s.beds.empty() || std::find(s.beds.begin(), s.beds.end(),
                                                             hub.bed()) != s.beds.end())}};
  }

  Response handle(const Request& req) {
    const auto path = path_of(std::string(req.target()));
    Response res = [&]() -> Response {
      if (path == "/api/health" && req.method() == http::verb::get) {
        return json_response(req, http::status::ok, {{"ok", true}, {"beds", hub.beds()}});
      }
      if (path == "/api/login") {
        if (req.method() != http::verb::post)
          return json_response(req, http::status::method_not_allowed, {{"error", "POST only"}});
        nlohmann::json body;
        try {
          body = nlohmann::json::parse(req.body());
        } catch (const nlohmann::json::exception&) {
          return json_response(req, http::status::bad_request,
                               {{"error", "the body must be JSON {\"user\", \"password\"}"}});
        }
        if (!body.is_object() || !body.contains("user") || !body["user"].is_string() ||
            !body.contains("password") || !body["password"].is_string()) {
          return json_response(req, http::status::bad_request,
                               {{"error", "'user' and 'password' must be strings"}});
        }
        LoginSession s;
        const auto user = body["user"].get<std::string>();
        const auto r = auth.login(user, body["password"].get<std::string>(), s,
                                  std::chrono::steady_clock::now());
        if (r == Authenticator::Result::kLockedOut) {
          log->warn("log-in of '{}' refused: locked out after repeated failures",
                    user.substr(0, 64));
          return json_response(
              req, http::status::too_many_requests,
              {{"error", "too many failed log-ins for this user: try again in a minute"}});
        }
        if (r != Authenticator::Result::kOk) {
          log->warn("log-in of '{}' refused: wrong user name or password", user.substr(0, 64));
          return json_response(req, http::status::unauthorized,
                               {{"error", "wrong user name or password"}});
        }
        log->info("user {} logged in ({})", s.user, role_name(s.role));
        auto out = me(s);
        out["token"] = s.token;
        auto res = json_response(req, http::status::ok, out);
        res.set(http::field::set_cookie, std::string(kCookie) + "=" + s.token +
                                             "; HttpOnly; SameSite=Strict; Path=/" +
                                             (tls ? "; Secure" : ""));
        return res;
      }
      if (path == "/api/logout") {
        if (req.method() != http::verb::post)
          return json_response(req, http::status::method_not_allowed, {{"error", "POST only"}});
        const auto token = cookie_token(req);
        if (!token.empty()) auth.logout(token);
        auto res = json_response(req, http::status::ok, {{"ok", true}});
        res.set(http::field::set_cookie,
                std::string(kCookie) + "=; Max-Age=0; HttpOnly; SameSite=Strict; Path=/");
        return res;
      }
      if (path == "/api/me" || path == "/api/stats") {
        const auto s = session_of(req);
        if (!s) return json_response(req, http::status::unauthorized, {{"error", "not logged in"}});
        if (path == "/api/me") return json_response(req, http::status::ok, me(*s));
        const auto st = hub.stats();
        return json_response(req, http::status::ok,
                             {{"samples", st.samples},
                              {"frames_sent", st.frames_sent},
                              {"dropped", st.dropped},
                              {"viewers", st.viewers},
                              {"latency_p50_us", st.latency_p50_us},
                              {"latency_p99_us", st.latency_p99_us},
                              {"latency_count", st.latency_count}});
      }
      if (req.method() != http::verb::get && req.method() != http::verb::head) {
        return json_response(req, http::status::method_not_allowed, {{"error", "GET only"}});
      }
      std::string file;
      if (path == "/" || path == "/index.html") {
        file = file_under(opt.web_root, "index.html");
      } else if (path.rfind("/static/", 0) == 0) {
        file = file_under(opt.web_root, path.substr(8));
      } else if (path.rfind("/vendor/uplot/", 0) == 0) {
        file = file_under(opt.uplot_dist, path.substr(14));
      }
      if (file.empty())
        return json_response(req, http::status::not_found,
                             {{"error", "not found: " + path.substr(0, 200)}});
      std::ifstream in(file, std::ios::binary);
      std::stringstream ss;
      ss << in.rdbuf();
      Response res{http::status::ok, req.version()};
      res.set(http::field::content_type, mime_of(file));
      res.set(http::field::cache_control, "no-cache");
      res.body() = ss.str();
      return res;
    }();
    secure_headers(res);
    res.keep_alive(req.keep_alive());
    res.prepare_payload();
    if (req.method() == http::verb::head) res.body().clear();
    return res;
  }

  void accept();
};

template <class Stream>
class WsSession : public std::enable_shared_from_this<WsSession<Stream>> {
 public:
  WsSession(Stream&& stream, Server::Impl& s, std::shared_ptr<Client> client,
            std::string subprotocol)
      : ws_(std::move(stream)),
        s_(s),
        client_(std::move(client)),
        subprotocol_(std::move(subprotocol)) {}
  ~WsSession() { s_.hub.detach(client_); }

  void run(Request req) {
    ws_.set_option(
        websocket::stream_base::timeout{std::chrono::seconds(10), std::chrono::seconds(20), true});
    ws_.set_option(
        websocket::stream_base::decorator([proto = subprotocol_](websocket::response_type& res) {
          res.set(http::field::server, "hybrid-rehab console");
          if (!proto.empty()) res.set(http::field::sec_websocket_protocol, proto);
        }));
    ws_.read_message_max(64 * 1024);
    ws_.async_accept(req,
                     beast::bind_front_handler(&WsSession::on_accept, this->shared_from_this()));
  }

 private:
  void on_accept(beast::error_code ec) {
    if (ec) return;
    std::weak_ptr<WsSession> weak = this->shared_from_this();
    client_->wake = [weak, ex = ws_.get_executor()] {
      net::post(ex, [weak] {
        if (auto self = weak.lock()) self->do_write();
      });
    };
    s_.hub.attach(client_);
    s_.hub.greet(client_);
    do_read();
  }

  void do_read() {
    ws_.async_read(buffer_,
                   beast::bind_front_handler(&WsSession::on_read, this->shared_from_this()));
  }

  void on_read(beast::error_code ec, std::size_t) {
    if (ec) {
      s_.log->info("viewer {} disconnected: {}", client_->viewer.user, ec.message());
      finished_ = true;
      s_.hub.detach(client_);
      return;
    }
    if (ws_.got_text()) {
      const auto text = beast::buffers_to_string(buffer_.data());
      if (client_->kind == Client::Kind::kConsole) {
        s_.hub.on_console_frame(client_, text);
      } else {
        s_.hub.on_foxglove_frame(client_, text);
      }
    }
    buffer_.consume(buffer_.size());
    do_read();
  }

  void do_write() {
    if (writing_ || finished_) return;
    if (client_->outbox.closed()) {
      // Its must-arrive messages overflowed: a viewer this far behind is closed.
      finished_ = true;
      s_.log->warn(
          "viewer {} stalled (its queue of messages that are never dropped overflowed): closed",
          client_->viewer.user);
      s_.hub.detach(client_);
      beast::get_lowest_layer(ws_).close();
      return;
    }
    const auto dropped =
        client_->kind == Client::Kind::kConsole ? client_->outbox.take_dropped() : 0;
    if (dropped > 0) {
      current_ = OutMessage{
          std::make_shared<const std::string>(nlohmann::json{
              {"type", "dropped"}, {"count", dropped}, {"total", client_->outbox.dropped_total()}}
                                                  .dump()),
          false, true, 0};
    } else if (!client_->outbox.pop(current_)) {
      return;
    }
    writing_ = true;
    ws_.text(!current_.binary);
    ws_.async_write(net::buffer(*current_.data),
                    beast::bind_front_handler(&WsSession::on_write, this->shared_from_this()));
  }

  void on_write(beast::error_code ec, std::size_t) {
    writing_ = false;
    if (ec) {
      finished_ = true;
      s_.hub.detach(client_);
      return;
    }
    s_.hub.frame_sent(current_.received_ns);
    current_ = OutMessage{};
    do_write();
  }

  websocket::stream<Stream> ws_;
  beast::flat_buffer buffer_;
  Server::Impl& s_;
  std::shared_ptr<Client> client_;
  std::string subprotocol_;
  OutMessage current_;
  bool writing_ = false;
  bool finished_ = false;
};

template <class Stream>
class HttpSession : public std::enable_shared_from_this<HttpSession<Stream>> {
 public:
  HttpSession(Stream&& stream, Server::Impl& s) : stream_(std::move(stream)), s_(s) {}

  void run() {
    if constexpr (std::is_same_v<Stream, TlsStream>) {
      beast::get_lowest_layer(stream_).expires_after(std::chrono::seconds(10));
      stream_.async_handshake(ssl::stream_base::server,
                              [self = this->shared_from_this()](beast::error_code ec) {
                                if (ec) return;
                                self->do_read();
                              });
    } else {
      do_read();
    }
  }

 private:
  void do_read() {
    parser_.emplace();
    parser_->header_limit(16 * 1024);
    parser_->body_limit(16 * 1024);
    beast::get_lowest_layer(stream_).expires_after(std::chrono::seconds(30));
    http::async_read(stream_, buffer_, *parser_,
                     beast::bind_front_handler(&HttpSession::on_read, this->shared_from_this()));
  }

  void on_read(beast::error_code ec, std::size_t) {
    if (ec == http::error::end_of_stream) return close();
    if (ec) return;
    Request req = parser_->release();
    if (websocket::is_upgrade(req)) return upgrade(std::move(req));
    res_ = std::make_shared<Response>(s_.handle(req));
    http::async_write(stream_, *res_,
                      [self = this->shared_from_this()](beast::error_code e, std::size_t) {
                        if (e) return;
                        if (self->res_->need_eof()) return self->close();
                        self->do_read();
                      });
  }

  void refuse(const Request& req, http::status status, const std::string& why) {
    res_ = std::make_shared<Response>(s_.json_response(req, status, {{"error", why}}));
    s_.secure_headers(*res_);
    res_->keep_alive(false);
    res_->prepare_payload();
    http::async_write(
        stream_, *res_,
        [self = this->shared_from_this()](beast::error_code, std::size_t) { self->close(); });
  }

  void upgrade(Request req) {
    const auto path = path_of(std::string(req.target()));
    const bool foxglove = path == "/foxglove";
    if (path != "/ws" && !foxglove)
      return refuse(req, http::status::not_found, "no WebSocket at " + path.substr(0, 100));
    if (foxglove && !s_.opt.foxglove)
      return refuse(req, http::status::not_found, "the Foxglove WebSocket is off (--foxglove)");
    // A page of another site may not use a therapist's log-in (cross-site WebSocket hijacking).
    if (const auto origin = req.find(http::field::origin); origin != req.end()) {
      const std::string o(origin->value());
      const auto host = req.find(http::field::host);
      const auto scheme_end = o.find("://");
      if (host == req.end() || scheme_end == std::string::npos ||
          o.substr(scheme_end + 3) != std::string(host->value())) {
        s_.log->warn("WebSocket from origin {} refused (not this console)", o.substr(0, 100));
        return refuse(req, http::status::forbidden, "cross-origin WebSocket refused");
      }
    }
    const auto session = s_.session_of(req);
    if (!session)
      return refuse(req, http::status::unauthorized, "not logged in (cookie or ?token=)");
    const std::string wanted = foxglove ? kFoxgloveSubprotocol : kConsoleSubprotocol;
    std::string proto;
    if (const auto it = req.find(http::field::sec_websocket_protocol); it != req.end()) {
      std::stringstream list{std::string(it->value())};
      std::string p;
      while (std::getline(list, p, ',')) {
        while (!p.empty() && p.front() == ' ') p.erase(p.begin());
        while (!p.empty() && p.back() == ' ') p.pop_back();
        if (p == wanted) proto = p;
      }
      if (proto.empty())
        return refuse(req, http::status::bad_request, "subprotocol must be " + wanted);
    }
    auto client = std::make_shared<Client>();
    client->kind = foxglove ? Client::Kind::kFoxglove : Client::Kind::kConsole;
    client->viewer = Viewer{session->user, session->role, session->beds};
    {
      beast::error_code ep_ec;
      const auto ep = beast::get_lowest_layer(stream_).socket().remote_endpoint(ep_ec);
      if (!ep_ec) client->remote = ep.address().to_string() + ":" + std::to_string(ep.port());
    }
    s_.log->info("{} viewer {} ({}) connected", foxglove ? "Foxglove" : "console", session->user,
                 role_name(session->role));
    beast::get_lowest_layer(stream_).expires_never();
    std::make_shared<WsSession<Stream>>(std::move(stream_), s_, std::move(client), proto)
        ->run(std::move(req));
  }

  void close() {
    if constexpr (std::is_same_v<Stream, TlsStream>) {
      beast::get_lowest_layer(stream_).expires_after(std::chrono::seconds(5));
      stream_.async_shutdown([self = this->shared_from_this()](beast::error_code) {});
    } else {
      beast::error_code ec;
      stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    }
  }

  Stream stream_;
  beast::flat_buffer buffer_;
  Server::Impl& s_;
  std::optional<http::request_parser<http::string_body>> parser_;
  std::shared_ptr<Response> res_;
};

void Server::Impl::accept() {
  acceptor.async_accept(net::make_strand(ioc), [this](beast::error_code ec, tcp::socket socket) {
    if (ec) {
      if (ec == net::error::operation_aborted) return;
      log->warn("accept: {}", ec.message());
    } else if (socket.set_option(tcp::no_delay(true), ec); ec) {
      log->warn("accept: TCP_NODELAY: {}", ec.message());
    } else if (tls) {
      std::make_shared<HttpSession<TlsStream>>(TlsStream(std::move(socket), *tls), *this)->run();
    } else {
      std::make_shared<HttpSession<PlainStream>>(PlainStream(std::move(socket)), *this)->run();
    }
    accept();
  });
}

Server::Server(ServerOptions options, Hub& hub, Authenticator& auth,
               std::shared_ptr<spdlog::logger> log)
    : impl_(std::make_unique<Impl>(std::move(options), hub, auth, std::move(log))) {}

Server::~Server() { stop(); }

void Server::start() {
  auto& s = *impl_;
  if (!s.opt.tls_cert.empty() || !s.opt.tls_key.empty()) {
    if (s.opt.tls_cert.empty() || s.opt.tls_key.empty())
      throw std::runtime_error("--tls-cert and --tls-key go together");
    s.tls = std::make_unique<ssl::context>(ssl::context::tls_server);
    s.tls->set_options(ssl::context::default_workarounds | ssl::context::no_sslv2 |
                       ssl::context::no_sslv3 | ssl::context::no_tlsv1 | ssl::context::no_tlsv1_1 |
                       ssl::context::single_dh_use);
    try {
      s.tls->use_certificate_chain_file(s.opt.tls_cert);
      s.tls->use_private_key_file(s.opt.tls_key, ssl::context::pem);
    } catch (const std::exception& e) {
      throw std::runtime_error("TLS certificate " + s.opt.tls_cert + " / key " + s.opt.tls_key +
                               ": " + e.what());
    }
  }
  beast::error_code ec;
  const auto address = net::ip::make_address(s.opt.bind, ec);
  if (ec) throw std::runtime_error("--bind " + s.opt.bind + ": not an IP address");
  const tcp::endpoint ep{address, static_cast<unsigned short>(s.opt.port)};
  s.acceptor.open(ep.protocol(), ec);
  if (!ec) s.acceptor.set_option(net::socket_base::reuse_address(true), ec);
  if (!ec) s.acceptor.bind(ep, ec);
  if (!ec) s.acceptor.listen(net::socket_base::max_listen_connections, ec);
  if (ec)
    throw std::runtime_error("cannot listen on " + s.opt.bind + ":" + std::to_string(s.opt.port) +
                             ": " + ec.message());
  s.bound_port = s.acceptor.local_endpoint().port();
  s.accept();
  for (int i = 0; i < std::max(1, s.opt.threads); ++i)
    s.threads.emplace_back([&s] { s.ioc.run(); });
}

int Server::port() const { return impl_->bound_port; }
bool Server::tls() const { return impl_->tls != nullptr; }

void Server::stop() {
  if (!impl_) return;
  auto& s = *impl_;
  beast::error_code ec;
  s.acceptor.close(ec);
  s.ioc.stop();
  for (auto& t : s.threads) {
    if (t.joinable()) t.join();
  }
  s.threads.clear();
}

}  // namespace rehab::console
