#pragma once
// The web server's guards: the token comparison, the Host check and the per-client rate limit.

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace snomote::web {

// True when `given` equals `secret`, in a time that depends on the length of `given` only,
// never on where the two first differ or on the secret's length (every byte of `given` is
// compared against the secret repeated). An empty secret matches nothing.
bool constantTimeEquals(std::string_view given, std::string_view secret);

// True when a request's Host header may be served (the defence against DNS rebinding: a page
// of an attacker's domain that re-resolves its name to 127.0.0.1 reaches the ssh tunnel, but
// its requests still carry the attacker's name in Host). Allowed: no Host at all (not a
// browser), an IPv4 or bracketed IPv6 literal, `localhost` and `*.localhost` (RFC 6761:
// browsers resolve them to loopback themselves), and the names in `allowed`, a comma-separated
// list (web.allowed_hosts, case-insensitive, `*` = any name). A port after the name is ignored.
bool hostAllowed(std::string_view host_header, std::string_view allowed);

// Token bucket per client address: each address may make `burst` requests at once and
// `rate_per_s` per second sustained. A fixed table of kMaxClients addresses; when it is full
// the address seen longest ago is forgotten (it comes back with a full bucket). Not
// thread-safe: the server calls it under its own lock.
class RateLimiter {
  public:
    static constexpr size_t kMaxClients = 64;
    static constexpr size_t kMaxAddress = 46;  // INET6_ADDRSTRLEN

    RateLimiter(double rate_per_s, double burst);
    // Takes one request's token for `address` at monotonic time `now_ns`; false = refuse (429).
    bool allow(std::string_view address, int64_t now_ns);
    size_t clients() const { return used_; }

  private:
    struct Entry {
        std::array<char, kMaxAddress> address{};
        size_t len = 0;
        double tokens = 0.0;
        int64_t last_ns = 0;
    };
    double rate_per_s_;
    double burst_;
    std::array<Entry, kMaxClients> table_{};
    size_t used_ = 0;
};

}  // namespace snomote::web
