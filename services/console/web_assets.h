// The console's page, script and style sheet, embedded at build time (embed_web.cmake).
#pragma once

#include <string>
#include <vector>

namespace concepttree::console {

struct WebAsset {
  std::string path;     // "/index.html"
  std::string content;
};

const std::vector<WebAsset>& WebAssets();

}  // namespace concepttree::console
