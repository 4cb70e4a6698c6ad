#include "services/console/console_server.h"

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "nlohmann/json.hpp"
#include "services/console/web_assets.h"

namespace concepttree::console {
namespace {

using nlohmann::json;
constexpr size_t kMaxBody = 64 * 1024;

void Send(httplib::Response& res, const ConsoleReply& r) {
  res.status = r.http_status;
  res.set_header("Cache-Control", "no-store");
  res.set_header("X-Content-Type-Options", "nosniff");
  res.set_content(r.body, r.content_type.c_str());
}

ConsoleReply Refused(int status, const std::string& message) {
  return {status, json({{"error", message}}).dump(), "application/json"};
}

Query Params(const httplib::Request& req) {
  Query q;
  for (const auto& [k, v] : req.params) q[k] = v;
  return q;
}

std::string Param(const httplib::Request& req, const char* name) {
  return req.has_param(name) ? req.get_param_value(name) : std::string();
}

// The JSON body of an action; strings only.
bool Body(const httplib::Request& req, Query* out, std::string* error) {
  if (req.body.size() > kMaxBody) {
    *error = absl::StrCat("the body has ", req.body.size(), " bytes; at most ", kMaxBody);
    return false;
  }
  const json j = json::parse(req.body.empty() ? "{}" : req.body, nullptr, false);
  if (j.is_discarded() || !j.is_object()) {
    *error = "the body must be a JSON object";
    return false;
  }
  for (const auto& [k, v] : j.items()) {
    if (v.is_string()) (*out)[k] = v.get<std::string>();
    else if (v.is_number()) (*out)[k] = v.dump();
    else if (k != "edits") {
      *error = absl::StrCat("field '", k.substr(0, 40), "' must be a string or a number");
      return false;
    }
  }
  return true;
}

// Long by design: the route table, one line per route.
void InstallApi(httplib::Server* http, ConsoleApi* api) {
  auto get = [http](const char* path, std::function<ConsoleReply(const httplib::Request&)> f) {
    http->Get(path, [f](const httplib::Request& req, httplib::Response& res) { Send(res, f(req)); });
  };
  get("/api/robots", [api](const httplib::Request&) { return api->Robots(); });
  get("/api/report", [api](const httplib::Request& r) { return api->Report(Param(r, "episode")); });
  get("/api/events", [api](const httplib::Request& r) {
    int64_t after = 0;
    int wait = 300;
    if (!Param(r, "after").empty() && !absl::SimpleAtoi(Param(r, "after"), &after))
      return Refused(400, "after must be an integer");
    if (!Param(r, "wait_ms").empty() && !absl::SimpleAtoi(Param(r, "wait_ms"), &wait))
      return Refused(400, "wait_ms must be an integer");
    return api->Events(Param(r, "episode"), after, wait);
  });
  get("/api/decision", [api](const httplib::Request& r) { return api->Decision(Param(r, "id")); });
  get("/api/frame", [api](const httplib::Request& r) {
    int64_t id = 0;
    if (!absl::SimpleAtoi(Param(r, "id"), &id) || id <= 0) return Refused(400, "id must be a positive frame id");
    return api->FramePng(id);
  });
  get("/api/tree", [api](const httplib::Request& r) { return api->Tree(Param(r, "task"), Param(r, "model")); });
  get("/api/audit", [api](const httplib::Request& r) { return api->Audit(Params(r)); });

  auto post = [http](const char* path, std::function<ConsoleReply(const Query&, const json&)> f) {
    http->Post(path, [f](const httplib::Request& req, httplib::Response& res) {
      if (req.get_header_value("X-CT-Console") != "1")
        return Send(res, Refused(403, "actions need the header X-CT-Console: 1 (sent by the console's page)"));
      Query q;
      std::string error;
      if (!Body(req, &q, &error)) return Send(res, Refused(400, error));
      const json j = json::parse(req.body.empty() ? "{}" : req.body, nullptr, false);
      Send(res, f(q, j));
    });
  };
  auto at = [](const Query& q, const char* k) {
    const auto it = q.find(k);
    return it == q.end() ? std::string() : it->second;
  };
  post("/api/approve", [api, at](const Query& q, const json&) {
    return api->Approve(at(q, "episode"), at(q, "decision"), at(q, "operator"));
  });
  post("/api/override", [api, at](const Query& q, const json&) {
    return api->Override(at(q, "episode"), at(q, "decision"), at(q, "skill"), at(q, "reason"), at(q, "operator"));
  });
  post("/api/control", [api, at](const Query& q, const json&) {
    return api->Control(at(q, "episode"), at(q, "action"), at(q, "operator"));
  });
  post("/api/estop", [api, at](const Query& q, const json&) {
    return api->EStop(at(q, "robot"), at(q, "reason"), at(q, "operator"));
  });
  post("/api/estop/reset", [api, at](const Query& q, const json&) {
    return api->ResetEStop(at(q, "robot"), at(q, "reason"), at(q, "operator"));
  });
  post("/api/diagnose", [api, at](const Query& q, const json&) { return api->Diagnose(at(q, "id"), at(q, "expected")); });
  post("/api/counterfactual",
       [api, at](const Query& q, const json&) { return api->Counterfactual(at(q, "id"), at(q, "skill")); });
  post("/api/intervene", [api, at](const Query& q, const json& j) {
    Query edits;
    if (j.contains("edits") && j["edits"].is_object())
      for (const auto& [k, v] : j["edits"].items()) edits[k] = v.is_string() ? v.get<std::string>() : v.dump();
    if (edits.empty()) return Refused(400, "edits must be an object of concept: value");
    return api->Intervene(at(q, "id"), edits, at(q, "operator"));
  });
}

}  // namespace

void InstallRoutes(httplib::Server* http, ConsoleApi* api, const std::string& host, int port) {
  http->set_payload_max_length(kMaxBody);
  const std::string hosts[] = {absl::StrCat(host, ":", port), absl::StrCat("localhost:", port)};
  http->set_pre_routing_handler([hosts](const httplib::Request& req, httplib::Response& res) {
    const std::string h = req.get_header_value("Host");
    if (h != hosts[0] && h != hosts[1]) {
      Send(res, Refused(421, absl::StrCat("this console answers only to Host ", hosts[0])));
      return httplib::Server::HandlerResponse::Handled;
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });
  for (const WebAsset& a : WebAssets()) {
    const std::string type = a.path.size() > 3 && a.path.substr(a.path.size() - 3) == ".js" ? "text/javascript"
                             : a.path.size() > 4 && a.path.substr(a.path.size() - 4) == ".css"
                                 ? "text/css"
                                 : "text/html; charset=utf-8";
    const std::string content = a.content;
    auto serve = [content, type](const httplib::Request&, httplib::Response& res) {
      res.set_header("Content-Security-Policy", "default-src 'self'; img-src 'self'; style-src 'self'");
      res.set_header("X-Content-Type-Options", "nosniff");
      res.set_content(content, type.c_str());
    };
    http->Get(a.path, serve);
    if (a.path == "/index.html") http->Get("/", serve);
  }
  InstallApi(http, api);
}

}  // namespace concepttree::console
