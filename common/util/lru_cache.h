// A small map that holds at most `capacity` entries and, when full, drops the one used least
// recently (found or put). Not locked: the owner guards it with its own mutex.
//   LruCache<std::string, std::shared_ptr<const Model>> cache(8);
//   if (const auto* m = cache.Find(version)) return *m;
//   cache.Put(version, built);
#pragma once

#include <cstddef>
#include <list>
#include <map>
#include <utility>

namespace concepttree::util {

template <typename Key, typename Value>
class LruCache {
 public:
  explicit LruCache(size_t capacity) : capacity_(capacity == 0 ? 1 : capacity) {}

  // The entry for `key`, now the most recently used; nullptr when absent.
  const Value* Find(const Key& key) {
    auto it = index_.find(key);
    if (it == index_.end()) return nullptr;
    order_.splice(order_.begin(), order_, it->second);
    return &it->second->second;
  }

  // Inserts or replaces `key`, the most recently used from now on.
  void Put(const Key& key, Value value) {
    if (auto it = index_.find(key); it != index_.end()) {
      it->second->second = std::move(value);
      order_.splice(order_.begin(), order_, it->second);
      return;
    }
    if (index_.size() >= capacity_) {
      index_.erase(order_.back().first);
      order_.pop_back();
    }
    order_.emplace_front(key, std::move(value));
    index_.emplace(key, order_.begin());
  }

  size_t size() const { return index_.size(); }

 private:
  size_t capacity_;
  std::list<std::pair<Key, Value>> order_;  // most recently used first
  std::map<Key, typename std::list<std::pair<Key, Value>>::iterator> index_;
};

}  // namespace concepttree::util
