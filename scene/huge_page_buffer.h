// A large, uninitialized array of trivially copyable values in memory the kernel may back with
// transparent huge pages (Linux: an anonymous mapping with madvise(MADV_HUGEPAGE)).
//
// Why: on the virtual machines this tool runs on, a page fault costs several microseconds, and a
// fresh 4 KiB page faults once when first written. The renderer's march blocks
// (render/march_blocks.h) are large enough for a fog scene that their faults show in the render
// time, and 2 MiB pages take 512 times fewer (measurements: docs/design-measurements.md, "Huge
// pages"). Where the kernel gives no huge pages (THP set to "never") the mapping still works with
// small pages; where the mapping fails, operator new is used. The contents are uninitialized: the
// owner writes every element before reading it.
#pragma once
#include <cstddef>
#include <type_traits>
#include <utility>

namespace caustic {

class HugePageBuffer {
 public:
  HugePageBuffer() = default;
  explicit HugePageBuffer(size_t bytes);
  ~HugePageBuffer();
  HugePageBuffer(HugePageBuffer&& other) noexcept;
  HugePageBuffer& operator=(HugePageBuffer&& other) noexcept;
  HugePageBuffer(const HugePageBuffer&) = delete;
  HugePageBuffer& operator=(const HugePageBuffer&) = delete;

  void* data() const { return data_; }
  size_t bytes() const { return bytes_; }
  bool empty() const { return bytes_ == 0; }

 private:
  void release() noexcept;
  void* data_ = nullptr;
  size_t bytes_ = 0;
  size_t mapped_ = 0;  // length of the mapping; 0 when the memory came from operator new
};

// The same for an array of T (trivially copyable: nothing is constructed or destroyed).
template <typename T>
class HugePageArray {
  static_assert(std::is_trivially_copyable_v<T>, "HugePageArray holds uninitialized values");

 public:
  HugePageArray() = default;
  explicit HugePageArray(size_t count) : buffer_(count * sizeof(T)), count_(count) {}
  HugePageArray(HugePageArray&& other) noexcept : buffer_(std::move(other.buffer_)), count_(std::exchange(other.count_, 0)) {}
  HugePageArray& operator=(HugePageArray&& other) noexcept {
    buffer_ = std::move(other.buffer_);
    count_ = std::exchange(other.count_, 0);
    return *this;
  }
  T* data() const { return static_cast<T*>(buffer_.data()); }
  size_t size() const { return count_; }
  bool empty() const { return count_ == 0; }
  T& operator[](size_t i) const { return data()[i]; }

 private:
  HugePageBuffer buffer_;
  size_t count_ = 0;
};

}  // namespace caustic
