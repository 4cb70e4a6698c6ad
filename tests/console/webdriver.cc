#include "tests/console/webdriver.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <thread>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "httplib.h"

namespace concepttree::console_test {
namespace {

constexpr char kChromium[] = "/usr/bin/chromium";
constexpr char kDriver[] = "/usr/bin/chromedriver";
constexpr char kElementKey[] = "element-6066-11e4-a52e-4f735466cecf";

int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t n = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n);
  close(fd);
  return ntohs(a.sin_port);
}

}  // namespace

WebDriver::~WebDriver() {
  if (!session_.empty()) (void)Call("DELETE", "/session/" + session_, nullptr);
  if (pid_ > 0) {
    kill(pid_, SIGTERM);
    waitpid(pid_, nullptr, 0);
  }
}

absl::Status WebDriver::Start(const std::string& log_path) {
  if (access(kChromium, X_OK) != 0 || access(kDriver, X_OK) != 0)
    return absl::NotFoundError(absl::StrCat("needs Debian's chromium and chromium-driver (", kChromium, ", ", kDriver,
                                            "): scripts/setup.sh installs them"));
  port_ = FreePort();
  pid_ = fork();
  if (pid_ == 0) {
    const int fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 1);
    dup2(fd, 2);
    const std::string port = absl::StrCat("--port=", port_);
    execl(kDriver, kDriver, port.c_str(), "--allowed-ips=127.0.0.1", static_cast<char*>(nullptr));
    _exit(127);
  }
  nlohmann::json caps = {
      {"capabilities",
       {{"alwaysMatch",
         {{"browserName", "chrome"},
          {"goog:chromeOptions",
           {{"binary", kChromium},
            {"args", {"--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                      "--window-size=1400,1600", "--no-first-run", "--disable-extensions"}}}}}}}}};
  absl::Status last = absl::UnavailableError("chromedriver did not start");
  for (int i = 0; i < 100; ++i) {  // up to 10 s for the driver to listen
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    auto r = Call("POST", "/session", caps);
    if (r.ok()) {
      session_ = (*r)["sessionId"].get<std::string>();
      return absl::OkStatus();
    }
    last = r.status();
  }
  return last;
}

absl::StatusOr<nlohmann::json> WebDriver::Call(const std::string& method, const std::string& path,
                                               const nlohmann::json& body) {
  httplib::Client c("127.0.0.1", port_);
  c.set_read_timeout(60, 0);
  c.set_connection_timeout(2, 0);
  httplib::Result r = method == "GET"      ? c.Get(path.c_str())
                      : method == "DELETE" ? c.Delete(path.c_str())
                                           : c.Post(path.c_str(), body.is_null() ? "{}" : body.dump(), "application/json");
  if (!r) return absl::UnavailableError(absl::StrCat("webdriver ", method, " ", path, ": ", httplib::to_string(r.error())));
  nlohmann::json j = nlohmann::json::parse(r->body, nullptr, false);
  if (j.is_discarded()) return absl::InternalError(absl::StrCat("webdriver ", path, ": not JSON: ", r->body.substr(0, 200)));
  if (r->status != 200)
    return absl::FailedPreconditionError(absl::StrCat("webdriver ", method, " ", path, ": HTTP ", r->status, " ",
                                                      j.value("value", nlohmann::json::object()).dump().substr(0, 400)));
  if (path == "/session") return j["value"];
  return j["value"];
}

absl::Status WebDriver::Open(const std::string& url) {
  return Call("POST", "/session/" + session_ + "/url", {{"url", url}}).status();
}

absl::StatusOr<std::string> WebDriver::Element(const std::string& css) {
  auto r = Call("POST", "/session/" + session_ + "/element", {{"using", "css selector"}, {"value", css}});
  if (!r.ok()) return r.status();
  return (*r)[kElementKey].get<std::string>();
}

absl::Status WebDriver::Click(const std::string& css) {
  auto e = Element(css);
  if (!e.ok()) return e.status();
  return Call("POST", "/session/" + session_ + "/element/" + *e + "/click", nlohmann::json::object()).status();
}

absl::Status WebDriver::Type(const std::string& css, const std::string& text) {
  auto e = Element(css);
  if (!e.ok()) return e.status();
  return Call("POST", "/session/" + session_ + "/element/" + *e + "/value", {{"text", text}}).status();
}

absl::StatusOr<std::string> WebDriver::Text(const std::string& css) {
  auto e = Element(css);
  if (!e.ok()) return e.status();
  auto r = Call("GET", "/session/" + session_ + "/element/" + *e + "/text", nullptr);
  if (!r.ok()) return r.status();
  return r->get<std::string>();
}

absl::StatusOr<nlohmann::json> WebDriver::Script(const std::string& body) {
  return Call("POST", "/session/" + session_ + "/execute/sync", {{"script", body}, {"args", nlohmann::json::array()}});
}

absl::Status WebDriver::Screenshot(const std::string& path) {
  auto r = Call("GET", "/session/" + session_ + "/screenshot", nullptr);
  if (!r.ok()) return r.status();
  std::string png;
  if (!absl::Base64Unescape(r->get<std::string>(), &png)) return absl::InternalError("screenshot is not base64");
  std::ofstream(path, std::ios::binary) << png;
  return absl::OkStatus();
}

}  // namespace concepttree::console_test
