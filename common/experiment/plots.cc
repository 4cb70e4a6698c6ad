// PNG plots of an experiment drawn with OpenCV (no plotting library in Debian's C++ stack
// that we depend on): the depth ablation, tree complexity and concept importance.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/experiment/experiment.h"
#include "common/metrics/episode_metrics.h"
#include "common/util/status_macros.h"

namespace concepttree::experiment {
namespace {

// BGR colours.
const cv::Scalar kBlack(30, 30, 30), kGrid(225, 225, 225), kAxis(90, 90, 90), kWhite(255, 255, 255);
const cv::Scalar kBlue(180, 110, 31), kOrange(14, 127, 255), kGreen(44, 160, 44), kRed(40, 39, 214);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

struct Stat {
  double mean = 0, std = 0;
  bool ok = false;
};

Stat MeanStdOf(const PerSeed& v) {
  std::vector<double> f;
  for (double x : v)
    if (std::isfinite(x)) f.push_back(x);
  Stat s;
  auto ms = metrics::ComputeMeanStd(f);
  if (!ms.ok()) return s;
  s.mean = ms->mean;
  s.std = ms->std;
  s.ok = true;
  return s;
}

void Text(cv::Mat& img, const std::string& s, cv::Point p, double scale, const cv::Scalar& c, int thick = 1,
          bool centre = false, bool right = false) {
  int base = 0;
  const cv::Size sz = cv::getTextSize(s, kFont, scale, thick, &base);
  if (centre) p.x -= sz.width / 2;
  if (right) p.x -= sz.width;
  cv::putText(img, s, p, kFont, scale, c, thick, cv::LINE_AA);
}

// A rectangular plot area with a linear y axis.
struct Axes {
  cv::Rect area;
  double y0 = 0, y1 = 1;
  int Y(double v) const {
    const double t = (v - y0) / std::max(1e-12, y1 - y0);
    return area.y + area.height - static_cast<int>(std::lround(std::clamp(t, 0.0, 1.0) * area.height));
  }
};

double NiceCeil(double v) {
  if (v <= 0) return 1;
  const double e = std::pow(10.0, std::floor(std::log10(v)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (v <= m * e) return m * e;
  return 10 * e;
}

// Tick count for an axis from 0 to a NiceCeil value: steps of 1, 2 or 5 times a power of ten.
int NiceTicks(double top) {
  const double e = std::pow(10.0, std::floor(std::log10(top)));
  const double m = top / e;
  if (std::abs(m - 2.0) < 1e-9) return 4;
  return 5;
}

void DrawYAxis(cv::Mat& img, const Axes& ax, int ticks, const std::string& fmt_suffix, const std::string& title,
               const std::string& ylabel) {
  cv::rectangle(img, ax.area, kWhite, cv::FILLED);
  for (int i = 0; i <= ticks; ++i) {
    const double v = ax.y0 + (ax.y1 - ax.y0) * i / ticks;
    const int y = ax.Y(v);
    cv::line(img, {ax.area.x, y}, {ax.area.x + ax.area.width, y}, kGrid, 1);
    std::string label = std::fabs(v - std::round(v)) < 1e-9 ? absl::StrCat(static_cast<long>(std::lround(v)))
                                                            : absl::StrFormat("%g", v);
    Text(img, label + fmt_suffix, {ax.area.x - 6, y + 4}, 0.38, kAxis, 1, false, true);
  }
  cv::rectangle(img, ax.area, kAxis, 1);
  Text(img, title, {ax.area.x + ax.area.width / 2, ax.area.y - 10}, 0.5, kBlack, 1, true);
  if (!ylabel.empty()) Text(img, ylabel, {ax.area.x - 6, ax.area.y - 10}, 0.38, kAxis, 1, false, true);
}

void Legend(cv::Mat& img, cv::Point p, const std::vector<std::pair<std::string, cv::Scalar>>& items) {
  for (const auto& [name, colour] : items) {
    cv::rectangle(img, cv::Rect(p.x, p.y - 9, 14, 10), colour, cv::FILLED);
    Text(img, name, {p.x + 19, p.y}, 0.4, kBlack);
    int base = 0;
    p.x += 19 + cv::getTextSize(name, kFont, 0.4, 1, &base).width + 18;
  }
}

std::string TaskName(const ExperimentResults& r, const std::string& id) {
  for (const auto& t : r.tasks)
    if (t.id == id) return t.name;
  return id;
}

// CR (%) over the max depth, with and without history, one panel per task.
absl::Status DepthPlot(const ExperimentResults& r, const std::string& path) {
  const int n = static_cast<int>(r.tasks.size());
  const int cols = std::min(n, 2), rows = (n + cols - 1) / cols;
  const int pw = n == 1 ? 720 : 560, ph = 330;
  cv::Mat img(rows * ph + 50, cols * pw, CV_8UC3, kWhite);
  Text(img, "ConceptTree: completion rate vs. max tree depth (mean, whiskers = std over seeds)", {cols * pw / 2, 28},
       0.55, kBlack, 1, true);
  for (int i = 0; i < n; ++i) {
    const std::string& task = r.tasks[i].id;
    Axes ax{cv::Rect(60 + (i % cols) * pw, 80 + (i / cols) * ph, pw - 90, ph - 100), 0, 100};
    DrawYAxis(img, ax, 5, "", TaskName(r, task), "CR %");
    std::vector<int> depths;
    for (const auto& p : r.depth)
      if (p.task == task && std::find(depths.begin(), depths.end(), p.depth) == depths.end()) depths.push_back(p.depth);
    std::sort(depths.begin(), depths.end());
    if (depths.empty()) continue;
    auto X = [&](int k) {
      return ax.area.x + static_cast<int>((k + 0.5) * ax.area.width / static_cast<double>(depths.size()));
    };
    for (size_t k = 0; k < depths.size(); ++k)
      Text(img, std::to_string(depths[k]), {X(static_cast<int>(k)), ax.area.y + ax.area.height + 16}, 0.4, kAxis, 1,
           true);
    Text(img, "max depth", {ax.area.x + ax.area.width / 2, ax.area.y + ax.area.height + 34}, 0.4, kAxis, 1, true);
    for (bool history : {true, false}) {
      const cv::Scalar colour = history ? kBlue : kOrange;
      std::vector<cv::Point> pts;
      for (size_t k = 0; k < depths.size(); ++k)
        for (const auto& p : r.depth)
          if (p.task == task && p.history == history && p.depth == depths[k]) {
            const Stat s = MeanStdOf(p.cr);
            if (!s.ok) continue;
            const int x = X(static_cast<int>(k));
            const int off = history ? -3 : 3;
            cv::line(img, {x + off, ax.Y(100 * (s.mean - s.std))}, {x + off, ax.Y(100 * (s.mean + s.std))}, colour, 1,
                     cv::LINE_AA);
            pts.emplace_back(x + off, ax.Y(100 * s.mean));
          }
      if (pts.size() > 1) cv::polylines(img, pts, false, colour, 2, cv::LINE_AA);
      for (const auto& p : pts) cv::circle(img, p, 4, colour, cv::FILLED, cv::LINE_AA);
    }
    Legend(img, {ax.area.x + 8, ax.area.y + 18}, {{"with history", kBlue}, {"without history", kOrange}});
  }
  if (!cv::imwrite(path, img)) return absl::InternalError(absl::StrCat("cannot write ", path));
  return absl::OkStatus();
}

// Used concepts, leaves and path length per depth and per ablation setting.
absl::Status ComplexityPlot(const ExperimentResults& r, const std::string& path) {
  const int n = static_cast<int>(r.tasks.size());
  const int pw = 470, ph = 250;
  const std::vector<std::string> metrics_names = {"used concepts (UC)", "leaves", "average path length (APL)"};
  cv::Mat img(n * ph + 70, 3 * pw + 40, CV_8UC3, kWhite);
  Text(img,
       "Tree complexity (ConceptTree, with history unless noted; mean over seeds, whiskers = std): depth 1..10 and "
       "ablation settings at the main depth",
       {(3 * pw + 40) / 2, 26}, 0.5, kBlack, 1, true);
  for (int i = 0; i < n; ++i) {
    const std::string& task = r.tasks[i].id;
    struct Group {
      std::string label;
      const PerSeed* v[3];
      cv::Scalar colour;
    };
    std::vector<Group> groups;
    std::vector<const DepthPoint*> dps;
    for (const auto& p : r.depth)
      if (p.task == task && p.history) dps.push_back(&p);
    std::sort(dps.begin(), dps.end(), [](auto* a, auto* b) { return a->depth < b->depth; });
    for (const DepthPoint* p : dps)
      groups.push_back({absl::StrCat(p->depth), {&p->used_concepts, &p->leaves, &p->path_length}, kBlue});
    const std::vector<std::pair<std::string, std::string>> settings = {
        {kSettingNoHistory, "noH"}, {kSettingNoSkillLoss, "noSL"}, {kSettingSimilarity, "sim"}, {kSettingRawLayer, "raw"}, {kSettingConditionedLayer, "std"},
        {kSettingInSampleConcepts, "inS"}};
    for (const auto& [name, shortname] : settings)
      for (const auto& s : r.settings)
        if (s.task == task && s.setting == name)
          groups.push_back({shortname, {&s.used_concepts, &s.leaves, &s.path_length}, kGreen});
    for (int mi = 0; mi < 3; ++mi) {
      double top = 1;
      for (const auto& g : groups) {
        const Stat s = MeanStdOf(*g.v[mi]);
        if (s.ok) top = std::max(top, s.mean + s.std);
      }
      Axes ax{cv::Rect(60 + mi * (pw + 10), 75 + i * ph, pw - 70, ph - 80), 0, NiceCeil(top)};
      DrawYAxis(img, ax, NiceTicks(ax.y1), "", absl::StrCat(TaskName(r, task), ": ", metrics_names[mi]), "");
      if (groups.empty()) continue;
      const double gw = ax.area.width / static_cast<double>(groups.size());
      for (size_t g = 0; g < groups.size(); ++g) {
        const int x0 = ax.area.x + static_cast<int>(g * gw + gw * 0.18);
        const int x1 = ax.area.x + static_cast<int>((g + 1) * gw - gw * 0.18);
        const Stat s = MeanStdOf(*groups[g].v[mi]);
        if (s.ok) {
          cv::rectangle(img, cv::Point(x0, ax.Y(s.mean)), cv::Point(x1, ax.Y(0)), groups[g].colour, cv::FILLED);
          const int xm = (x0 + x1) / 2;
          cv::line(img, {xm, ax.Y(s.mean - s.std)}, {xm, ax.Y(s.mean + s.std)}, kBlack, 1, cv::LINE_AA);
        }
        Text(img, groups[g].label, {(x0 + x1) / 2, ax.area.y + ax.area.height + 15}, 0.36, kAxis, 1, true);
      }
    }
  }
  Legend(img, {60, n * ph + 60},
         {{"max depth d (with history)", kBlue},
          {"at the main depth: noH = w/o history, noSL = w/o skill loss, sim = similarity target", kGreen}});
  if (!cv::imwrite(path, img)) return absl::InternalError(absl::StrCat("cannot write ", path));
  return absl::OkStatus();
}

// Per-path concept importance of one task, with and without history.
absl::Status ImportancePlot(const ExperimentResults& r, const std::string& task, const std::string& path) {
  const ImportanceResult* with = nullptr;
  const ImportanceResult* without = nullptr;
  for (const auto& x : r.importance)
    if (x.task == task) (x.history ? with : without) = &x;
  const TaskInfo* info = nullptr;
  for (const auto& t : r.tasks)
    if (t.id == task) info = &t;
  if (!info || (!with && !without)) return absl::OkStatus();
  const int m = info->num_concepts;
  std::vector<double> a(m, 0), b(m, 0);
  for (int k = 0; k < m; ++k) {
    if (with) a[k] = MeanStdOf(with->tree_importance[k]).mean;
    if (without) b[k] = MeanStdOf(without->tree_importance[k]).mean;
  }
  std::vector<int> order(m);
  for (int k = 0; k < m; ++k) order[k] = k;
  std::stable_sort(order.begin(), order.end(), [&](int x, int y) { return a[x] + b[x] > a[y] + b[y]; });
  const int row_h = 26, label_w = 300, bar_w = 440;
  cv::Mat img(110 + m * row_h, label_w + bar_w + 90, CV_8UC3, kWhite);
  Text(img, absl::StrCat(info->name, ": concept importance on test decision paths (ConceptTree, depth ",
                         r.options.main_depth, ", mean over seeds)"),
       {img.cols / 2, 26}, 0.5, kBlack, 1, true);
  double top = 0;
  for (int k = 0; k < m; ++k) top = std::max({top, a[k], b[k]});
  top = NiceCeil(std::max(top, 0.05));
  const int x0 = label_w;
  const int ticks = NiceTicks(top);
  for (int t = 0; t <= ticks; ++t) {
    const int x = x0 + bar_w * t / ticks;
    cv::line(img, {x, 60}, {x, 60 + m * row_h}, kGrid, 1);
    Text(img, absl::StrFormat("%g", top * t / ticks), {x, 75 + m * row_h}, 0.38, kAxis, 1, true);
  }
  for (int i = 0; i < m; ++i) {
    const int k = order[i];
    const int y = 60 + i * row_h;
    Text(img, info->concepts[k], {x0 - 8, y + 17}, 0.42, kBlack, 1, false, true);
    cv::rectangle(img, cv::Point(x0, y + 3), cv::Point(x0 + static_cast<int>(bar_w * a[k] / top), y + 12), kBlue,
                  cv::FILLED);
    cv::rectangle(img, cv::Point(x0, y + 13), cv::Point(x0 + static_cast<int>(bar_w * b[k] / top), y + 22), kOrange,
                  cv::FILLED);
  }
  cv::line(img, {x0, 60}, {x0, 60 + m * row_h}, kAxis, 1);
  Legend(img, {x0, 100 + m * row_h}, {{"with history", kBlue}, {"without history", kOrange}});
  if (!cv::imwrite(path, img)) return absl::InternalError(absl::StrCat("cannot write ", path));
  return absl::OkStatus();
}

}  // namespace

absl::Status WritePlots(const ExperimentResults& r, const std::string& dir, std::vector<std::string>* written) {
  RETURN_IF_ERROR(DepthPlot(r, dir + "/depth_ablation.png"));
  written->push_back("depth_ablation.png");
  RETURN_IF_ERROR(ComplexityPlot(r, dir + "/tree_complexity.png"));
  written->push_back("tree_complexity.png");
  for (const auto& t : r.tasks) {
    const std::string name = absl::StrCat("concept_importance_", t.id, ".png");
    RETURN_IF_ERROR(ImportancePlot(r, t.id, dir + "/" + name));
    written->push_back(name);
  }
  return absl::OkStatus();
}

}  // namespace concepttree::experiment
