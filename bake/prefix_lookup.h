// Exact lookups of object paths and section prefixes by hash (issue 28 item 3, "object paths
// compared by interned ids, not memcmp"). The beams of a light-image triangle match every path of
// one corner against the other corners' paths and every section prefix against the sections
// found so far; done by linear search, that is quadratic in the paths per ray, which a nested
// dispersive glass makes hundreds (tools/soak's nested_glass-5800000191: 40% of its bake in those
// searches and their memcmp). Each lookup here finds the same item the linear search finds (the
// first in list order), through a hash map of the first item per hash, confirmed by comparing
// the codes, and by the linear search itself on a hash collision; short lists keep the linear
// search, which is faster there.
#pragma once
#include "light_paths.h"

#include <algorithm>
#include <cstdint>
#include <vector>

namespace caustic::bake {

// Lists at most this long are searched linearly (no map is built).
inline constexpr size_t kLinearLookupMax = 24;

// FNV-1a over the codes' bytes, extended one code at a time (the hash of a whole object path is
// LightPath::objectPathHash).
inline constexpr uint64_t kPrefixHashSeed = 1469598103934665603ull;
inline uint64_t extendPrefixHash(uint64_t h, uint32_t code) {
  for (int byte = 0; byte < 4; ++byte) {
    h ^= (code >> (8 * byte)) & 0xffu;
    h *= 1099511628211ull;
  }
  return h;
}
inline uint64_t prefixHash(const uint32_t* codes, size_t n) {
  uint64_t h = kPrefixHashSeed;
  for (size_t i = 0; i < n; ++i) h = extendPrefixHash(h, codes[i]);
  return h;
}
inline uint64_t prefixHash(const std::vector<uint32_t>& codes) { return prefixHash(codes.data(), codes.size()); }

// The first item (in the order added) under each hash: open addressing with linear probing in
// one flat array (a map's node per item cost as much as the searches it saved).
class FirstByHash {
 public:
  void reserve(size_t n) {
    if (2 * n > slots_.size()) rehash(2 * n);
  }
  void add(uint64_t hash, uint32_t item) {  // an earlier item under the hash stays
    if (2 * (count_ + 1) > slots_.size()) rehash(std::max<size_t>(32, 2 * (count_ + 1)));
    if (insert(hash, item)) ++count_;
  }
  // The first item equal to the key: `equal(item)` compares one, `scan()` is the linear search
  // (returning an item or -1), used only when the first item under the hash is another key.
  // -1 when no item has the key's hash, hence none equals it.
  template <class Equal, class Scan>
  int64_t find(uint64_t hash, Equal&& equal, Scan&& scan) const {
    if (slots_.empty()) return -1;
    const size_t mask = slots_.size() - 1;
    for (size_t i = size_t(mix(hash)) & mask;; i = (i + 1) & mask) {
      const Slot& s = slots_[i];
      if (s.itemPlusOne == 0) return -1;
      if (s.hash == hash) return equal(s.itemPlusOne - 1) ? int64_t(s.itemPlusOne - 1) : scan();
    }
  }

 private:
  struct Slot {
    uint64_t hash = 0;
    uint32_t itemPlusOne = 0;  // 0: empty
  };
  static uint64_t mix(uint64_t h) { return (h ^ (h >> 29)) * 0xbf58476d1ce4e5b9ull >> 7; }
  bool insert(uint64_t hash, uint32_t item) {
    const size_t mask = slots_.size() - 1;
    for (size_t i = size_t(mix(hash)) & mask;; i = (i + 1) & mask) {
      Slot& s = slots_[i];
      if (s.itemPlusOne == 0) {
        s = {hash, item + 1};
        return true;
      }
      if (s.hash == hash) return false;
    }
  }
  void rehash(size_t atLeast) {
    size_t n = 32;
    while (n < atLeast) n *= 2;
    std::vector<Slot> old(n);
    old.swap(slots_);
    for (const Slot& s : old)  // in slot order: one item per hash, so the order does not matter
      if (s.itemPlusOne) insert(s.hash, s.itemPlusOne - 1);
  }
  std::vector<Slot> slots_;
  size_t count_ = 0;
};

// Whether a list that grows at its end holds a prefix (`codesAt(i)`: item i's codes, `size` items
// now): a linear search while the list is short, by hash beyond (the items added since the last
// call are indexed first).
class GrowingPrefixIndex {
 public:
  template <class CodesAt>
  bool contains(const std::vector<uint32_t>& key, size_t size, CodesAt&& codesAt) {
    auto scan = [&]() -> int64_t {
      for (size_t i = 0; i < size; ++i)
        if (codesAt(i) == key) return int64_t(i);
      return -1;
    };
    if (size <= kLinearLookupMax) return scan() >= 0;
    for (; indexed_ < size; ++indexed_) index_.add(prefixHash(codesAt(indexed_)), uint32_t(indexed_));
    return index_.find(prefixHash(key), [&](uint32_t i) { return codesAt(i) == key; }, scan) >= 0;
  }
  void clear() {
    index_ = FirstByHash();
    indexed_ = 0;
  }

 private:
  FirstByHash index_;
  size_t indexed_ = 0;
};

// A list of prefixes (sections or beams, by their codes) searched by value: `codesOf(item)` gives
// an item's codes.
template <class Item, class CodesOf>
class PrefixList {
 public:
  PrefixList(const std::vector<Item>& items, CodesOf codesOf) : items_(items), codesOf_(codesOf) {
    if (items.size() <= kLinearLookupMax) return;
    indexed_ = true;
    index_.reserve(items.size());
    for (size_t i = 0; i < items.size(); ++i) index_.add(prefixHash(codesOf_(items[i])), uint32_t(i));
  }
  // The first item whose codes equal `key`, or null.
  const Item* find(const std::vector<uint32_t>& key) const {
    if (!indexed_) return scan(key);
    const int64_t i = index_.find(
        prefixHash(key), [&](uint32_t item) { return codesOf_(items_[item]) == key; },
        [&]() -> int64_t {
          const Item* s = scan(key);
          return s ? int64_t(s - items_.data()) : -1;
        });
    return i < 0 ? nullptr : &items_[size_t(i)];
  }

 private:
  const Item* scan(const std::vector<uint32_t>& key) const {
    for (const Item& it : items_)
      if (codesOf_(it) == key) return &it;
    return nullptr;
  }
  const std::vector<Item>& items_;
  CodesOf codesOf_;
  bool indexed_ = false;
  FirstByHash index_;
};

// One corner's paths (a ray's tree), searched by whole object path and by section prefix.
class PathLookup {
 public:
  explicit PathLookup(const std::vector<LightPath>& paths) : paths_(paths) {
    if (paths.size() <= kLinearLookupMax) return;
    indexed_ = true;
    byPath_.reserve(paths.size());
    for (size_t i = 0; i < paths.size(); ++i) byPath_.add(paths[i].objectPathHash, uint32_t(i));
  }

  // findSamePath (light_paths.h): the first path with p's object path, or null.
  const LightPath* same(const LightPath& p) const {
    if (!indexed_) return findSamePath(paths_, p);
    const int64_t i = byPath_.find(
        p.objectPathHash, [&](uint32_t item) { return paths_[item].sameObjectPath(p); },
        [&]() -> int64_t {
          const LightPath* q = findSamePath(paths_, p);
          return q ? int64_t(q - paths_.data()) : -1;
        });
    return i < 0 ? nullptr : &paths_[size_t(i)];
  }

  // The first path that has the section named by `prefix` (its codes 0..k, and a node k + 1), or
  // null. The prefix index is built at the first call.
  const LightPath* withSection(const std::vector<uint32_t>& prefix) const {
    if (!indexed_) return scanSection(prefix);
    if (!prefixesBuilt_) buildPrefixes();
    const int64_t i = byPrefix_.find(
        prefixHash(prefix), [&](uint32_t item) { return hasSection(paths_[item], prefix); },
        [&]() -> int64_t {
          const LightPath* q = scanSection(prefix);
          return q ? int64_t(q - paths_.data()) : -1;
        });
    return i < 0 ? nullptr : &paths_[size_t(i)];
  }

 private:
  static bool hasSection(const LightPath& p, const std::vector<uint32_t>& prefix) {
    return p.nodes.size() > prefix.size() && std::equal(prefix.begin(), prefix.end(), p.objectPath.begin());
  }
  const LightPath* scanSection(const std::vector<uint32_t>& prefix) const {
    for (const LightPath& p : paths_)
      if (hasSection(p, prefix)) return &p;
    return nullptr;
  }
  void buildPrefixes() const {
    for (size_t i = 0; i < paths_.size(); ++i) {
      const LightPath& p = paths_[i];
      uint64_t h = kPrefixHashSeed;
      for (size_t n = 1; n < p.nodes.size() && n <= p.objectPath.size(); ++n) {
        h = extendPrefixHash(h, p.objectPath[n - 1]);
        byPrefix_.add(h, uint32_t(i));
      }
    }
    prefixesBuilt_ = true;
  }
  const std::vector<LightPath>& paths_;
  bool indexed_ = false;
  FirstByHash byPath_;
  mutable bool prefixesBuilt_ = false;
  mutable FirstByHash byPrefix_;
};

}  // namespace caustic::bake
