#pragma once
// Deterministic random numbers for the simulator. Hand-written (not <random>'s distributions,
// whose output differs between standard libraries) so a run is bit-for-bit repeatable for a
// seed on every platform.

#include <cmath>
#include <cstdint>

namespace snomote::sim {

// SplitMix64 finaliser: a good 64-bit mix, also used to hash (frame, pixel) for sensor noise.
inline uint64_t mix64(uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

class Rng {
public:
    explicit Rng(uint64_t seed = 1) : state_(mix64(seed)) {}
    uint64_t next() {
        state_ += 0x9E3779B97F4A7C15ull;
        uint64_t z = state_;
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    }
    // Uniform in [0, 1).
    double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
    double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
    // Standard normal (Box-Muller, one value per call).
    double normal() {
        const double u1 = 1.0 - uniform();  // (0, 1]
        const double u2 = uniform();
        return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
    }
    double normal(double mean, double sd) { return mean + sd * normal(); }
    // Advances the stream by n draws of next() (as if they had been made).
    void skip(uint64_t n) { state_ += n * 0x9E3779B97F4A7C15ull; }

private:
    uint64_t state_;
};

// A derived seed for an independent stream (terrain, texture, GPS, ...).
inline uint64_t subSeed(uint64_t seed, uint64_t stream) { return mix64(seed * 0x100000001B3ull ^ stream); }

}  // namespace snomote::sim
