// How sure the concept layer was about the concepts a decision's path tests: the smallest
// max(c, 1 - c) over the path's steps (1 for a path without tests). Beside Decision.min_margin
// (how near a value came to its threshold) it is what the uncertainty gate reads
// (RunEpisodeRequest.gate) and what the experiment's gating curve sweeps.
//
// Thread-safety: pure function.
#pragma once

#include "concepttree/v1/common.pb.h"

namespace concepttree::model {

double PathConfidence(const v1::DecisionPath& path);

}  // namespace concepttree::model
