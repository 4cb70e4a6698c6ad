// A VLM endpoint's reply as the labeler reads it: the chat-completions body (ParseChatReply)
// and the answer inside it (ParseLabelReply, fences and all), on arbitrary bytes — what a
// hostile or broken endpoint can send (issue 10 "VLM reply parsing").
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "common/vlm/chat_client.h"
#include "common/vlm/label_reply.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace vlm = concepttree::vlm;
  static const std::vector<std::string> kNames = {"door_open", "cup_visible", "bread_inside_microwave"};
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  auto labels = vlm::ParseLabelReply(bytes, kNames);
  if (labels.ok() && labels->size() != kNames.size()) __builtin_trap();  // an answer is whole or refused
  auto reply = vlm::ParseChatReply(bytes);
  if (reply.ok()) (void)vlm::ParseLabelReply(reply->content, kNames);
  return 0;
}
