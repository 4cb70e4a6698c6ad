// Internal to the experiment runner: filing per-seed values into ExperimentResults (each
// experiment seed runs into its own part, the parts are filed in seed order), and the
// statistics of the concept values on the test decision paths.
#pragma once

#include <vector>

#include "common/experiment/experiment.h"

namespace concepttree::experiment::internal {

// The entry of `list` with `entry`'s key (T::Key()), appended as `entry` when there is none.
template <typename T>
T& FindOrAdd(std::vector<T>& list, T entry) {
  for (T& x : list)
    if (x.Key() == entry.Key()) return x;
  list.push_back(std::move(entry));
  return list.back();
}

// v[seed] = x, growing v with NaN.
void Put(PerSeed& v, int seed, double x);

// Files one seed's part of the results into `res`, in the order the part created its entries.
void FileSeed(const ExperimentResults& part, int s, ExperimentResults* res);
void FileSeedAccuracy(const ConceptAccuracyResult& part, int s, ConceptAccuracyResult* acc);

// How true the concept values on the test decision paths of `t` are (path_accuracy,
// path_margin, path_uses / path_wrong of `acc`).
void PathConceptStats(const TaskData& d, const TreeRun& t, int seed, ConceptAccuracyResult* acc);

}  // namespace concepttree::experiment::internal
