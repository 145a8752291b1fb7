// HugePageBuffer / HugePageArray (scene/huge_page_buffer.h): every byte of every size is usable
// (below one huge page from operator new, from a mapping above), aligned for any scalar type, and
// moves hand the memory over, leaving the source empty. A buffer that is too short or a mapping
// released twice shows here (and under ASan in the sanitizer stage).
#include "scene/huge_page_buffer.h"

#include <gtest/gtest.h>

#include <cstddef>
#include <cstdint>
#include <utility>

namespace caustic {
namespace {

TEST(HugePageBuffer, EverySizeHoldsItsBytesAndMovesHandThemOver) {
  for (const size_t bytes : {size_t(0), size_t(1), size_t(4095), (size_t(2) << 20) - 1, size_t(2) << 20,
                             (size_t(5) << 20) + 3}) {
    HugePageBuffer buffer(bytes);
    ASSERT_EQ(buffer.bytes(), bytes);
    ASSERT_EQ(buffer.empty(), bytes == 0);
    if (bytes == 0) continue;
    ASSERT_NE(buffer.data(), nullptr);
    EXPECT_EQ(reinterpret_cast<uintptr_t>(buffer.data()) % alignof(std::max_align_t), 0u) << bytes;
    auto* p = static_cast<unsigned char*>(buffer.data());
    for (size_t i = 0; i < bytes; ++i) p[i] = static_cast<unsigned char>(i * 131u + 7u);
    HugePageBuffer moved(std::move(buffer));
    EXPECT_TRUE(buffer.empty());
    EXPECT_EQ(buffer.data(), nullptr);
    HugePageBuffer assigned(16);
    assigned = std::move(moved);  // releases its own 16 bytes
    EXPECT_TRUE(moved.empty());
    ASSERT_EQ(assigned.bytes(), bytes);
    const auto* q = static_cast<const unsigned char*>(assigned.data());
    size_t wrong = 0;
    for (size_t i = 0; i < bytes; ++i) wrong += q[i] != static_cast<unsigned char>(i * 131u + 7u);
    EXPECT_EQ(wrong, 0u) << bytes << " bytes";
  }
}

TEST(HugePageBuffer, ArraysCountElementsAndEmptyOnMove) {
  HugePageArray<double> a(3u << 18);  // 6 MiB: a mapping
  ASSERT_EQ(a.size(), size_t(3u << 18));
  for (size_t i = 0; i < a.size(); ++i) a[i] = double(i);
  HugePageArray<double> b;
  b = std::move(a);
  EXPECT_TRUE(a.empty());
  EXPECT_EQ(a.size(), 0u);
  ASSERT_EQ(b.size(), size_t(3u << 18));
  EXPECT_EQ(b[12345], 12345.0);
  EXPECT_EQ(b[b.size() - 1], double(b.size() - 1));
}

}  // namespace
}  // namespace caustic
