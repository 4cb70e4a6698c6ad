// Test helper: a W3C WebDriver client (cpp-httplib, loopback) for Debian's chromedriver driving
// headless chromium — just what the console's browser test needs: open a page, find elements,
// click, type, run a script, take a screenshot.
//
//   WebDriver wd;                                   // starts chromedriver on a free port
//   ASSERT_TRUE(wd.Start().ok());
//   wd.Open("http://127.0.0.1:50060/");
//   wd.Click("#approve-btn");
//   nlohmann::json v = wd.Script("return document.title");
//
// Thread-safety: one thread.
#pragma once

#include <sys/types.h>

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "nlohmann/json.hpp"

namespace concepttree::console_test {

class WebDriver {
 public:
  WebDriver() = default;
  ~WebDriver();
  WebDriver(const WebDriver&) = delete;
  WebDriver& operator=(const WebDriver&) = delete;

  // NOT_FOUND (with the reason) when chromium or chromedriver is not installed.
  absl::Status Start(const std::string& log_path);
  absl::Status Open(const std::string& url);
  absl::Status Click(const std::string& css);
  absl::Status Type(const std::string& css, const std::string& text);
  absl::StatusOr<std::string> Text(const std::string& css);
  absl::StatusOr<nlohmann::json> Script(const std::string& body);
  // Writes a PNG of the window.
  absl::Status Screenshot(const std::string& path);

 private:
  absl::StatusOr<nlohmann::json> Call(const std::string& method, const std::string& path, const nlohmann::json& body);
  absl::StatusOr<std::string> Element(const std::string& css);

  pid_t pid_ = 0;
  int port_ = 0;
  std::string session_;
};

}  // namespace concepttree::console_test
