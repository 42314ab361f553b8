#pragma once
// One flat JSON object per line, printed by the benchmarks.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace snomote::bench {

class JsonLine {
public:
    explicit JsonLine(std::string_view bench);
    JsonLine& add(std::string_view key, double value);
    JsonLine& add(std::string_view key, int64_t value);
    JsonLine& add(std::string_view key, int value) { return add(key, static_cast<int64_t>(value)); }
    JsonLine& add(std::string_view key, uint64_t value) {
        return add(key, static_cast<int64_t>(value));
    }
    JsonLine& add(std::string_view key, bool value);
    // A number with `decimals` digits after the point (%.*f), e.g. degrees to 1e-9; null when
    // not finite.
    JsonLine& addFixed(std::string_view key, double value, int decimals);
    JsonLine& add(std::string_view key, std::string_view value);
    JsonLine& add(std::string_view key, const char* value) {
        return add(key, std::string_view(value));
    }
    // Prints the object and a newline on stdout, and flushes.
    void print() const;
    std::string str() const;

private:
    void key(std::string_view k);
    std::string text_;
};

// Option helpers: the value after `name` in args, or `def` when absent. Return false (with a
// message on stderr) when the value is not a number.
bool optionDouble(const std::vector<std::string>& args, std::string_view name, double def,
                  double& out);
bool optionString(const std::vector<std::string>& args, std::string_view name,
                  const std::string& def, std::string& out);
bool hasFlag(const std::vector<std::string>& args, std::string_view name);

// Median of a copy of `v` (0 when empty).
double median(std::vector<double> v);
// Nearest-rank percentile p in [0, 100] of a copy of `v`.
double percentile(std::vector<double> v, double p);

}  // namespace snomote::bench
