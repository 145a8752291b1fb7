// Large arrays in transparent huge pages (huge_page_buffer.h).
#include "scene/huge_page_buffer.h"

#include <sys/mman.h>

#include <new>
#include <utility>

namespace caustic {
namespace {

constexpr size_t kHugePage = size_t(2) << 20;  // x86-64's transparent huge page
// Below this a mapping of its own is not worth it (and cannot hold a huge page).
constexpr size_t kMinMappedBytes = kHugePage;

}  // namespace

HugePageBuffer::HugePageBuffer(size_t bytes) : bytes_(bytes) {
  if (bytes == 0) return;
  if (bytes >= kMinMappedBytes) {
    const size_t length = (bytes + kHugePage - 1) / kHugePage * kHugePage;
    void* p = ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p != MAP_FAILED) {
#ifdef MADV_HUGEPAGE
      ::madvise(p, length, MADV_HUGEPAGE);  // advice only: small pages where it is refused
#endif
      data_ = p;
      mapped_ = length;
      return;
    }
  }
  data_ = ::operator new(bytes);  // throws std::bad_alloc like any allocation
}

HugePageBuffer::~HugePageBuffer() { release(); }

HugePageBuffer::HugePageBuffer(HugePageBuffer&& other) noexcept
    : data_(std::exchange(other.data_, nullptr)),
      bytes_(std::exchange(other.bytes_, 0)),
      mapped_(std::exchange(other.mapped_, 0)) {}

HugePageBuffer& HugePageBuffer::operator=(HugePageBuffer&& other) noexcept {
  if (this != &other) {
    release();
    data_ = std::exchange(other.data_, nullptr);
    bytes_ = std::exchange(other.bytes_, 0);
    mapped_ = std::exchange(other.mapped_, 0);
  }
  return *this;
}

void HugePageBuffer::release() noexcept {
  if (!data_) return;
  if (mapped_ > 0) ::munmap(data_, mapped_);
  else ::operator delete(data_);
  data_ = nullptr;
  bytes_ = mapped_ = 0;
}

}  // namespace caustic
