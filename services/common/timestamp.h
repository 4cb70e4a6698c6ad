// The current wall-clock time as a protobuf Timestamp, to the nanosecond the clock gives.
// (protobuf 3.21's TimeUtil::GetCurrentTime() has whole seconds only, which puts decisions of
// the same second out of order in an audit.)
//   *event.mutable_time() = NowTimestamp();
#pragma once

#include <google/protobuf/timestamp.pb.h>
#include <google/protobuf/util/time_util.h>

#include <chrono>
#include <cstdint>

namespace concepttree::services {

inline google::protobuf::Timestamp NowTimestamp() {
  const auto ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch());
  return google::protobuf::util::TimeUtil::NanosecondsToTimestamp(ns.count());
}

// A Timestamp as nanoseconds since the epoch.
inline int64_t TimestampToNs(const google::protobuf::Timestamp& t) {
  return google::protobuf::util::TimeUtil::TimestampToNanoseconds(t);
}

}  // namespace concepttree::services
