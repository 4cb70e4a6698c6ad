#include "common/model/path_confidence.h"

#include <algorithm>

namespace concepttree::model {

double PathConfidence(const v1::DecisionPath& path) {
  double c = 1.0;
  for (const v1::PathStep& s : path.steps()) c = std::min(c, std::max(s.value(), 1.0 - s.value()));
  return c;
}

}  // namespace concepttree::model
