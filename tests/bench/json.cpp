#include "json.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace snomote::bench {

JsonLine::JsonLine(std::string_view bench) {
    text_ = "{";
    add("bench", bench);
}

void JsonLine::key(std::string_view k) {
    if (text_.size() > 1) text_ += ", ";
    text_ += '"';
    text_ += k;
    text_ += "\": ";
}

JsonLine& JsonLine::add(std::string_view k, double value) {
    key(k);
    if (!std::isfinite(value)) {
        text_ += "null";  // JSON has no NaN or infinity
        return *this;
    }
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.6g", value);
    text_ += buf;
    return *this;
}

JsonLine& JsonLine::addFixed(std::string_view k, double value, int decimals) {
    key(k);
    if (!std::isfinite(value)) {
        text_ += "null";
        return *this;
    }
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", decimals, value);
    text_ += buf;
    return *this;
}

JsonLine& JsonLine::add(std::string_view k, int64_t value) {
    key(k);
    text_ += std::to_string(value);
    return *this;
}

JsonLine& JsonLine::add(std::string_view k, bool value) {
    key(k);
    text_ += value ? "true" : "false";
    return *this;
}

JsonLine& JsonLine::add(std::string_view k, std::string_view value) {
    key(k);
    text_ += '"';
    for (char c : value) {
        if (c == '"' || c == '\\') {
            text_ += '\\';
            text_ += c;
        } else if (static_cast<unsigned char>(c) < 0x20) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", c);
            text_ += buf;
        } else {
            text_ += c;
        }
    }
    text_ += '"';
    return *this;
}

std::string JsonLine::str() const { return text_ + "}"; }

void JsonLine::print() const {
    std::printf("%s\n", str().c_str());
    std::fflush(stdout);
}

bool optionString(const std::vector<std::string>& args, std::string_view name,
                  const std::string& def, std::string& out) {
    out = def;
    for (size_t i = 0; i < args.size(); ++i) {
        if (args[i] != name) continue;
        if (i + 1 >= args.size()) {
            std::fprintf(stderr, "option %s needs a value\n", std::string(name).c_str());
            return false;
        }
        out = args[i + 1];
    }
    return true;
}

bool optionDouble(const std::vector<std::string>& args, std::string_view name, double def,
                  double& out) {
    std::string s;
    if (!optionString(args, name, "", s)) return false;
    if (s.empty()) {
        out = def;
        return true;
    }
    char* end = nullptr;
    out = std::strtod(s.c_str(), &end);
    if (end == s.c_str() || *end != '\0') {
        std::fprintf(stderr, "option %s: '%s' is not a number\n", std::string(name).c_str(),
                     s.c_str());
        return false;
    }
    return true;
}

bool hasFlag(const std::vector<std::string>& args, std::string_view name) {
    return std::find(args.begin(), args.end(), name) != args.end();
}

double percentile(std::vector<double> v, double p) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    size_t rank = static_cast<size_t>(std::ceil(p / 100.0 * static_cast<double>(v.size())));
    rank = std::clamp<size_t>(rank, 1, v.size());
    return v[rank - 1];
}

double median(std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace snomote::bench
