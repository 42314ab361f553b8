#include "snomote/web/security.h"

#include <algorithm>
#include <cstring>

namespace snomote::web {

bool constantTimeEquals(std::string_view given, std::string_view secret) {
    if (secret.empty()) return false;
    // Every byte of `given` is compared with the secret repeated, and the length difference is
    // folded in, so the loop runs given.size() times whatever the contents. volatile keeps the
    // compiler from turning the accumulation into an early exit.
    volatile unsigned char diff = given.size() == secret.size() ? 0 : 1;
    for (size_t i = 0; i < given.size(); ++i)
        diff = static_cast<unsigned char>(diff |
                                          (static_cast<unsigned char>(given[i]) ^
                                           static_cast<unsigned char>(secret[i % secret.size()])));
    return diff == 0;
}

RateLimiter::RateLimiter(double rate_per_s, double burst)
    : rate_per_s_(rate_per_s), burst_(std::max(1.0, burst)) {}

bool RateLimiter::allow(std::string_view address, int64_t now_ns) {
    address = address.substr(0, kMaxAddress);
    Entry* e = nullptr;
    for (size_t i = 0; i < used_; ++i) {
        Entry& c = table_[i];
        if (c.len == address.size() && std::memcmp(c.address.data(), address.data(), c.len) == 0) {
            e = &c;
            break;
        }
    }
    if (!e) {
        if (used_ < kMaxClients) {
            e = &table_[used_++];
        } else {
            e = &*std::min_element(
                table_.begin(), table_.end(),
                [](const Entry& a, const Entry& b) { return a.last_ns < b.last_ns; });
        }
        std::memcpy(e->address.data(), address.data(), address.size());
        e->len = address.size();
        e->tokens = burst_;
        e->last_ns = now_ns;
    }
    const double dt_s = static_cast<double>(std::max<int64_t>(0, now_ns - e->last_ns)) * 1e-9;
    e->tokens = std::min(burst_, e->tokens + dt_s * rate_per_s_);
    e->last_ns = std::max(e->last_ns, now_ns);
    if (e->tokens < 1.0) return false;
    e->tokens -= 1.0;
    return true;
}

}  // namespace snomote::web
