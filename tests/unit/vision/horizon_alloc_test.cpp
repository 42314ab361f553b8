// Heap allocations per frame of the horizon detector and the CLAHE enhancer after warm-up.
// Counts every operator new and, outside sanitizer builds, every malloc-family call (OpenCV
// allocates with malloc/posix_memalign through cv::fastMalloc), by interposing glibc's.
#include <gtest/gtest.h>

// Replacing the global operator new/delete pair is the point of this file.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <new>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "snomote/vision/baselines.h"
#include "snomote/vision/enhance.h"
#include "snomote/vision/horizon.h"
#include "synthetic.h"

namespace {
std::atomic<long> g_new_calls{0};
std::atomic<long> g_malloc_calls{0};
}  // namespace

void* operator new(std::size_t n) {
    ++g_new_calls;
    if (void* p = std::malloc(n ? n : 1)) return p;
    throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
    std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
    std::free(p);
}

#if !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
void* malloc(size_t n) {
    ++g_malloc_calls;
    return __libc_malloc(n);
}
void* calloc(size_t a, size_t b) {
    ++g_malloc_calls;
    return __libc_calloc(a, b);
}
void* realloc(void* p, size_t n) {
    ++g_malloc_calls;
    return __libc_realloc(p, n);
}
int posix_memalign(void** out, size_t align, size_t n) {
    ++g_malloc_calls;
    *out = __libc_memalign(align, n);
    return *out ? 0 : ENOMEM;
}
}
constexpr bool kCountsMalloc = true;
#else
constexpr bool kCountsMalloc = false;
#endif

namespace snomote::vision {
namespace {

struct Counts {
    long news;
    long mallocs;
};

template <typename F>
Counts count(F&& f) {
    const long n0 = g_new_calls.load();
    const long m0 = g_malloc_calls.load();
    f();
    return {g_new_calls.load() - n0, g_malloc_calls.load() - m0};
}

class AllocTest : public ::testing::Test {
  protected:
    void SetUp() override { cv::setNumThreads(1); }  // the pool's own bookkeeping aside
};

TEST_F(AllocTest, HorizonDetectorAllocatesOnlyInsideOpenCv) {
    const cv::Size size(640, 480);
    const cv::Mat a = test::scene(
        size, [](double x) { return 200 + 0.1 * x; }, 200, 2, 120, 8, 1);
    const cv::Mat b = test::scene(
        size, [](double x) { return 180 - 0.2 * x; }, 210, 2, 110, 9, 2);
    HorizonDetector det(HorizonParams{}, size);
    const HorizonLine pred{240.0, 0.0};
    for (int i = 0; i < 3; ++i) {
        det.detect(b, pred);
        det.detect(a, pred);
    }
    const Counts c = count([&] { det.detect(a, pred); });
    // The same OpenCV calls detect() makes, on the same frame, into preallocated buffers.
    const HorizonParams p;
    cv::Mat small(240, 320, CV_8UC1), blurred(240, 320, CV_8UC1), edges(240, 320, CV_8UC1);
    auto opencv = [&] {
        cv::resize(a, small, small.size(), 0, 0, cv::INTER_AREA);
        cv::GaussianBlur(small, blurred, cv::Size(0, 0), p.blur_sigma_px);
        cv::Canny(blurred, edges, p.canny_low, p.canny_high, 3, false);
    };
    opencv();
    const Counts base = count(opencv);
    // Everything beyond OpenCV's own scratch buffers is preallocated.
    EXPECT_EQ(c.news, base.news);
    if (kCountsMalloc) {
        EXPECT_EQ(c.mallocs, base.mallocs);
    }
    std::printf(
        "HorizonDetector::detect: %ld operator new, %ld malloc-family calls per frame, "
        "all inside cv::resize/GaussianBlur/Canny\n",
        c.news, c.mallocs);
}

// Which OpenCV calls of the pipeline allocate on preallocated outputs (printed for the record).
TEST_F(AllocTest, OpenCvCallsOnPreallocatedBuffers) {
    const cv::Size size(640, 480);
    const cv::Mat a = test::scene(
        size, [](double x) { return 200 + 0.1 * x; }, 200, 2, 120, 8, 1);
    cv::Mat small(240, 320, CV_8UC1), blurred(240, 320, CV_8UC1), edges(240, 320, CV_8UC1);
    auto run = [&](const char* name, auto&& f) {
        f();
        f();
        const Counts c = count(f);
        std::printf("%-14s new %ld, malloc-family %ld\n", name, c.news, c.mallocs);
    };
    run("resize", [&] { cv::resize(a, small, small.size(), 0, 0, cv::INTER_AREA); });
    run("GaussianBlur", [&] { cv::GaussianBlur(small, blurred, cv::Size(0, 0), 1.2); });
    run("Canny", [&] { cv::Canny(blurred, edges, 12, 36, 3, false); });
    SUCCEED();
}

TEST_F(AllocTest, EnhancerAllocatesOnlyInsideOpenCv) {
    const cv::Size size(640, 480);
    const cv::Mat a = test::scene(
        size, [](double) { return 200; }, 200, 2, 120, 8, 1);
    Enhancer enh(EnhanceParams{}, size);
    enh.apply(a);
    enh.apply(a);
    const Counts c = count([&] { enh.apply(a); });
    cv::Ptr<cv::CLAHE> clahe = cv::createCLAHE(EnhanceParams{}.clip_limit, cv::Size(8, 8));
    cv::Mat out(size, CV_8UC1);
    clahe->apply(a, out);
    const Counts base = count([&] { clahe->apply(a, out); });
    EXPECT_EQ(c.news, base.news);
    if (kCountsMalloc) {
        EXPECT_EQ(c.mallocs, base.mallocs);
    }
    std::printf("Enhancer::apply: %ld operator new, %ld malloc-family calls, inside cv::CLAHE\n",
                c.news, c.mallocs);
}

}  // namespace
}  // namespace snomote::vision
