#include "alloc_counter.h"

#include <cstddef>
#include <cstdlib>
#include <new>

#if defined(__SANITIZE_ADDRESS__)
#define SNOMOTE_ALLOC_VIA_SANITIZER 1
// From the sanitizer runtime (sanitizer/allocator_interface.h, which GCC does not install).
extern "C" int __sanitizer_install_malloc_and_free_hooks(
    void (*malloc_hook)(const volatile void*, size_t), void (*free_hook)(const volatile void*));
#endif

namespace {

thread_local bool t_counting = false;
thread_local uint64_t t_count = 0;
thread_local uint64_t t_largest = 0;

inline void note(size_t size) {
    if (!t_counting) return;
    ++t_count;
    if (size > t_largest) t_largest = size;
}

}  // namespace

#if defined(SNOMOTE_ALLOC_VIA_SANITIZER)

namespace {
void onMalloc(const volatile void*, size_t size) { note(size); }
void onFree(const volatile void*) {}
const int kHooksInstalled = __sanitizer_install_malloc_and_free_hooks(onMalloc, onFree);
}  // namespace

namespace snomote::test {
bool countsMalloc() { return kHooksInstalled != 0; }
}  // namespace snomote::test

#else

// glibc's own entry points, so the interposed functions below can forward to them.
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
void __libc_free(void*);

void* malloc(size_t size) {
    note(size);
    return __libc_malloc(size);
}
void* calloc(size_t n, size_t size) {
    note(n * size);
    return __libc_calloc(n, size);
}
void* realloc(void* p, size_t size) {
    note(size);
    return __libc_realloc(p, size);
}
void free(void* p) { __libc_free(p); }
void* memalign(size_t align, size_t size) {
    note(size);
    return __libc_memalign(align, size);
}
void* aligned_alloc(size_t align, size_t size) {
    note(size);
    return __libc_memalign(align, size);
}
int posix_memalign(void** out, size_t align, size_t size) {
    note(size);
    void* p = __libc_memalign(align, size);
    if (!p) return 12;  // ENOMEM
    *out = p;
    return 0;
}
}

void* operator new(size_t size) {
    void* p = malloc(size ? size : 1);
    if (!p) throw std::bad_alloc();
    return p;
}
void* operator new[](size_t size) { return operator new(size); }
void* operator new(size_t size, const std::nothrow_t&) noexcept { return malloc(size ? size : 1); }
void* operator new[](size_t size, const std::nothrow_t&) noexcept {
    return malloc(size ? size : 1);
}
void* operator new(size_t size, std::align_val_t al) {
    void* p = memalign(static_cast<size_t>(al), size ? size : 1);
    if (!p) throw std::bad_alloc();
    return p;
}
void* operator new[](size_t size, std::align_val_t al) { return operator new(size, al); }
void operator delete(void* p) noexcept { free(p); }
void operator delete[](void* p) noexcept { free(p); }
void operator delete(void* p, size_t) noexcept { free(p); }
void operator delete[](void* p, size_t) noexcept { free(p); }
void operator delete(void* p, std::align_val_t) noexcept { free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { free(p); }
void operator delete(void* p, size_t, std::align_val_t) noexcept { free(p); }
void operator delete[](void* p, size_t, std::align_val_t) noexcept { free(p); }

namespace snomote::test {
bool countsMalloc() { return true; }
}  // namespace snomote::test

#endif

namespace snomote::test {

AllocCounter::AllocCounter() {
    t_count = 0;
    t_largest = 0;
    t_counting = true;
}
AllocCounter::~AllocCounter() { t_counting = false; }
uint64_t AllocCounter::count() const { return t_count; }
uint64_t AllocCounter::largest() const { return t_largest; }

}  // namespace snomote::test
