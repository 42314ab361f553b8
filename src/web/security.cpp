#include "snomote/web/security.h"

#include <arpa/inet.h>

#include <algorithm>
#include <cctype>
#include <cstring>
#include <string>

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

namespace {

bool equalsIgnoringCase(std::string_view a, std::string_view b) {
    return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
               return std::tolower(static_cast<unsigned char>(x)) ==
                      std::tolower(static_cast<unsigned char>(y));
           });
}

std::string_view trimmed(std::string_view s) {
    while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
    while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
    return s;
}

bool isAddressLiteral(int family, std::string_view text) {
    if (text.empty() || text.size() > 64) return false;
    const std::string z(text);
    unsigned char buf[16];
    return ::inet_pton(family, z.c_str(), buf) == 1;
}

}  // namespace

bool hostAllowed(std::string_view host_header, std::string_view allowed) {
    std::string_view host = trimmed(host_header);
    if (host.empty()) return true;
    if (host.front() == '[') {
        const size_t close = host.find(']');
        return close != std::string_view::npos &&
               isAddressLiteral(AF_INET6, host.substr(1, close - 1)) &&
               (close + 1 == host.size() || host[close + 1] == ':');
    }
    // Strip ":port" (a name or IPv4 literal has no colon of its own).
    if (const size_t colon = host.find(':'); colon != std::string_view::npos) {
        const std::string_view port = host.substr(colon + 1);
        if (port.empty() || port.size() > 5 || !std::all_of(port.begin(), port.end(), [](char c) {
                return std::isdigit(static_cast<unsigned char>(c));
            }))
            return false;
        host = host.substr(0, colon);
    }
    if (host.empty()) return false;
    if (isAddressLiteral(AF_INET, host)) return true;
    if (host.back() == '.') host.remove_suffix(1);  // "localhost." is the same name
    constexpr std::string_view kLocal = "localhost";
    if (equalsIgnoringCase(host, kLocal)) return true;
    if (host.size() > kLocal.size() + 1 && host[host.size() - kLocal.size() - 1] == '.' &&
        equalsIgnoringCase(host.substr(host.size() - kLocal.size()), kLocal))
        return true;
    while (!allowed.empty()) {
        const size_t comma = allowed.find(',');
        const std::string_view entry = trimmed(allowed.substr(0, comma));
        if (entry == "*" || (!entry.empty() && equalsIgnoringCase(entry, host))) return true;
        if (comma == std::string_view::npos) break;
        allowed.remove_prefix(comma + 1);
    }
    return false;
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
