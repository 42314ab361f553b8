#include "snomote/core/config.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <sstream>
#include <toml++/toml.h>

namespace snomote::core {
namespace {

struct SectionSpec {
    const char* name;
    const char* doc;
};

const std::vector<SectionSpec>& sections() {
    static const std::vector<SectionSpec> kSections = {
#define SNOMOTE_CONFIG_SECTION(sec, doc) {#sec, doc},
#define SNOMOTE_CONFIG_KEY(sec, key, type, def, lo, hi, reload, doc)
#define SNOMOTE_CONFIG_ENUM(sec, key, def, choices, reload, doc)
#define SNOMOTE_CONFIG_SECRET(sec, key, doc)
#define SNOMOTE_CONFIG_END(sec)
#include "snomote/core/config_keys.def"
#undef SNOMOTE_CONFIG_SECTION
#undef SNOMOTE_CONFIG_KEY
#undef SNOMOTE_CONFIG_ENUM
#undef SNOMOTE_CONFIG_SECRET
#undef SNOMOTE_CONFIG_END
    };
    return kSections;
}

std::string where(const std::string& name, const toml::source_region& src) {
    return name + ":" + std::to_string(src.begin.line);
}

size_t editDistance(std::string_view a, std::string_view b) {
    std::vector<size_t> row(b.size() + 1);
    for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
    for (size_t i = 1; i <= a.size(); ++i) {
        size_t diag = row[0];
        row[0] = i;
        for (size_t j = 1; j <= b.size(); ++j) {
            const size_t up = row[j];
            row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] != b[j - 1])});
            diag = up;
        }
    }
    return row[b.size()];
}

// " (did you mean 'x'?)" for the closest known name within two edits, else "".
std::string suggestion(std::string_view unknown, const std::vector<std::string>& known) {
    const std::string* best = nullptr;
    size_t best_d = 3;
    for (const std::string& k : known) {
        const size_t d = editDistance(unknown, k);
        if (d < best_d) {
            best_d = d;
            best = &k;
        }
    }
    return best ? " (did you mean '" + *best + "'?)" : "";
}

const char* typeName(KeyType t) {
    switch (t) {
        case KeyType::Bool: return "a boolean";
        case KeyType::Int: return "an integer";
        case KeyType::Double: return "a number";
        case KeyType::String: return "a string";
    }
    return "?";
}

std::string formatNumber(double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.15g", v);
    return buf;
}

bool choiceAllowed(const char* choices, const std::string& value) {
    std::string_view all(choices);
    size_t start = 0;
    while (start <= all.size()) {
        size_t bar = all.find('|', start);
        if (bar == std::string_view::npos) bar = all.size();
        if (all.substr(start, bar - start) == value) return true;
        start = bar + 1;
    }
    return false;
}

// Checks one value against its spec and stores it. Returns an error message or "".
std::string assign(const KeySpec& spec, const toml::node& node, Config& cfg) {
    void* field = spec.field(cfg);
    switch (spec.type) {
        case KeyType::Bool:
            if (!node.is_boolean()) return std::string("expected ") + typeName(spec.type);
            *static_cast<bool*>(field) = node.as_boolean()->get();
            return "";
        case KeyType::Int: {
            if (!node.is_integer()) return std::string("expected ") + typeName(spec.type);
            const int64_t v = node.as_integer()->get();
            if (static_cast<double>(v) < spec.min || static_cast<double>(v) > spec.max)
                return std::to_string(v) + " is out of range [" + formatNumber(spec.min) + ", " +
                       formatNumber(spec.max) + "]";
            *static_cast<int64_t*>(field) = v;
            return "";
        }
        case KeyType::Double: {
            double v = 0.0;
            if (node.is_integer())
                v = static_cast<double>(node.as_integer()->get());
            else if (node.is_floating_point())
                v = node.as_floating_point()->get();
            else
                return std::string("expected ") + typeName(spec.type);
            if (!std::isfinite(v) || v < spec.min || v > spec.max)
                return formatNumber(v) + " is out of range [" + formatNumber(spec.min) + ", " +
                       formatNumber(spec.max) + "]";
            *static_cast<double*>(field) = v;
            return "";
        }
        case KeyType::String: {
            if (!node.is_string()) return std::string("expected ") + typeName(spec.type);
            const std::string& v = node.as_string()->get();
            if (spec.choices && !choiceAllowed(spec.choices, v))
                return "'" + v + "' is not one of " + spec.choices;
            *static_cast<std::string*>(field) = v;
            return "";
        }
    }
    return "unsupported type";
}

std::string formatValue(const KeySpec& spec, const Config& cfg) {
    void* field = spec.field(const_cast<Config&>(cfg));
    switch (spec.type) {
        case KeyType::Bool: return *static_cast<bool*>(field) ? "true" : "false";
        case KeyType::Int: return std::to_string(*static_cast<int64_t*>(field));
        case KeyType::Double: {
            std::string s = formatNumber(*static_cast<double*>(field));
            if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
            return s;
        }
        case KeyType::String: {
            std::ostringstream os;
            os << toml::value<std::string>(*static_cast<std::string*>(field));
            return os.str();
        }
    }
    return "";
}

bool sameValue(const KeySpec& spec, const Config& a, const Config& b) {
    return formatValue(spec, a) == formatValue(spec, b);
}

}  // namespace

const std::vector<KeySpec>& configSchema() {
    static const std::vector<KeySpec> kSchema = {
#define SNOMOTE_CONFIG_SECTION(sec, doc)
#define SNOMOTE_CONFIG_KEY(sec, key, type, def, lo, hi, reload, doc)                          \
    {#sec, #key, KeyType::type, static_cast<double>(lo), static_cast<double>(hi), reload, doc, \
     nullptr, [](Config& c) -> void* { return &c.sec.key; }},
#define SNOMOTE_CONFIG_ENUM(sec, key, def, choices, reload, doc)          \
    {#sec, #key, KeyType::String, 0.0, 0.0, reload, doc, choices, \
     [](Config& c) -> void* { return &c.sec.key; }},
#define SNOMOTE_CONFIG_SECRET(sec, key, doc)                     \
    {#sec, #key, KeyType::String, 0.0, 0.0, false, doc, nullptr, \
     [](Config& c) -> void* { return &c.sec.key; }, true},
#define SNOMOTE_CONFIG_END(sec)
#include "snomote/core/config_keys.def"
#undef SNOMOTE_CONFIG_SECTION
#undef SNOMOTE_CONFIG_KEY
#undef SNOMOTE_CONFIG_ENUM
#undef SNOMOTE_CONFIG_SECRET
#undef SNOMOTE_CONFIG_END
    };
    return kSchema;
}

const char* sectionDoc(std::string_view section) {
    for (const SectionSpec& s : sections())
        if (section == s.name) return s.doc;
    return nullptr;
}

// The 1-based line of the first byte >= 0x80 outside a comment, or 0. toml++ 3.3 (Debian 12)
// reaches __builtin_unreachable() in its Unicode whitespace test for many non-ASCII code points
// between tokens (found by tests/fuzz/config_fuzz: bytes EF BB BE, U+FEFE), so such text must
// not reach it. Comments may hold any UTF-8; a leading byte-order mark is allowed. Keys and
// values are ASCII in this schema, so a non-ASCII byte elsewhere is an error either way.
static size_t firstNonAsciiLine(std::string_view text) {
    size_t line = 1;
    bool comment = false;
    size_t i = text.substr(0, 3) == "\xEF\xBB\xBF" ? 3 : 0;
    for (; i < text.size(); ++i) {
        const auto c = static_cast<unsigned char>(text[i]);
        if (c == '\n') {
            ++line;
            comment = false;
        } else if (c == '#') {
            comment = true;
        } else if (c >= 0x80 && !comment) {
            return line;
        }
    }
    return 0;
}

bool parseConfig(std::string_view text, const std::string& name, Config& out, ConfigError& error) {
    Config cfg;
    toml::table root;
    if (const size_t line = firstNonAsciiLine(text); line != 0) {
        error.message = name + ":" + std::to_string(line) +
                        ": non-ASCII character outside a comment (keys and values are ASCII)";
        return false;
    }
    try {
        root = toml::parse(text, name);
    } catch (const toml::parse_error& e) {
        error.message = where(name, e.source()) + ": syntax error: " + std::string(e.description());
        return false;
    }
    std::vector<std::string> section_names;
    for (const SectionSpec& s : sections()) section_names.emplace_back(s.name);
    for (auto&& [sec_key, sec_node] : root) {
        const std::string sec(sec_key.str());
        if (!sectionDoc(sec)) {
            error.message = where(name, sec_key.source()) + ": unknown " +
                            (sec_node.is_table() ? "section [" + sec + "]" : "key '" + sec + "'") +
                            suggestion(sec, section_names);
            return false;
        }
        const toml::table* tbl = sec_node.as_table();
        if (!tbl) {
            error.message = where(name, sec_node.source()) + ": '" + sec + "' must be a section [" +
                            sec + "]";
            return false;
        }
        std::vector<std::string> keys;
        for (const KeySpec& k : configSchema())
            if (sec == k.section) keys.emplace_back(k.key);
        for (auto&& [key, node] : *tbl) {
            const std::string k(key.str());
            const KeySpec* spec = nullptr;
            for (const KeySpec& s : configSchema())
                if (sec == s.section && k == s.key) spec = &s;
            if (!spec) {
                error.message = where(name, key.source()) + ": unknown key '" + sec + "." + k +
                                "'" + suggestion(k, keys);
                return false;
            }
            const std::string what = assign(*spec, node, cfg);
            if (!what.empty()) {
                error.message = where(name, node.source()) + ": " + sec + "." + k + ": " + what;
                return false;
            }
        }
    }
    cfg.source_path = name;
    timespec ts{};
    clock_gettime(CLOCK_REALTIME, &ts);
    cfg.load_time_ns = static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
    out = std::move(cfg);
    return true;
}

bool loadConfig(const std::string& path, Config& out, ConfigError& error) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        error.message = path + ": cannot open: " + std::strerror(errno);
        return false;
    }
    struct stat st {};
    std::string text;
    std::string problem;
    if (::fstat(fd, &st) != 0) {
        problem = std::strerror(errno);
    } else if (!S_ISREG(st.st_mode)) {
        problem = "not a regular file";
    } else {
        char buf[8192];
        for (;;) {
            const ssize_t n = ::read(fd, buf, sizeof buf);
            if (n < 0 && errno == EINTR) continue;
            if (n < 0) problem = std::strerror(errno);
            if (n <= 0) break;
            text.append(buf, static_cast<size_t>(n));
        }
    }
    ::close(fd);
    if (!problem.empty()) {
        error.message = path + ": cannot read: " + problem;
        return false;
    }
    return parseConfig(text, path, out, error);
}

void copyConfigKey(const KeySpec& k, const Config& from, Config& to) {
    // KeySpec::field takes a mutable Config; `from` is only read.
    const void* src = k.field(const_cast<Config&>(from));
    void* dst = k.field(to);
    switch (k.type) {
        case KeyType::Bool: *static_cast<bool*>(dst) = *static_cast<const bool*>(src); break;
        case KeyType::Int: *static_cast<int64_t*>(dst) = *static_cast<const int64_t*>(src); break;
        case KeyType::Double: *static_cast<double*>(dst) = *static_cast<const double*>(src); break;
        case KeyType::String:
            *static_cast<std::string*>(dst) = *static_cast<const std::string*>(src);
            break;
    }
}

std::vector<std::string> applyReload(const Config& fresh, Config& live) {
    std::vector<std::string> ignored;
    for (const KeySpec& spec : configSchema()) {
        if (sameValue(spec, fresh, live)) continue;
        if (!spec.reloadable) {
            ignored.push_back(std::string(spec.section) + "." + spec.key);
            continue;
        }
        copyConfigKey(spec, fresh, live);
    }
    live.source_path = fresh.source_path;
    live.load_time_ns = fresh.load_time_ns;
    return ignored;
}

namespace {

// The value as formatConfig shows it: a URL's password (scheme://user:password@host/...)
// masked unless secrets are included.
std::string shownValue(const KeySpec& spec, const Config& cfg, Secrets secrets) {
    std::string v = formatValue(spec, cfg);
    if (secrets == Secrets::Include || spec.type != KeyType::String) return v;
    const size_t scheme = v.find("://");
    if (scheme == std::string::npos) return v;
    const size_t host_start = scheme + 3;
    const size_t authority_end = std::min(v.find('/', host_start), v.size());
    const size_t at = v.rfind('@', authority_end);
    if (at == std::string::npos || at < host_start) return v;
    const size_t colon = v.find(':', host_start);
    if (colon == std::string::npos || colon > at) return v;
    return v.replace(colon + 1, at - colon - 1, "***");
}

}  // namespace

std::string formatConfig(const Config& cfg, Secrets secrets) {
    std::ostringstream os;
    os << "# snomoted effective configuration"
       << (cfg.source_path.empty() ? " (built-in defaults)" : " from " + cfg.source_path) << "\n";
    for (const SectionSpec& sec : sections()) {
        os << "\n# " << sec.doc << "\n[" << sec.name << "]\n";
        for (const KeySpec& k : configSchema()) {
            if (std::strcmp(k.section, sec.name) != 0) continue;
            os << "# " << k.doc;
            if (k.type == KeyType::Int || k.type == KeyType::Double)
                os << " [" << formatNumber(k.min) << ", " << formatNumber(k.max) << "]";
            if (k.choices) os << " (" << k.choices << ")";
            if (k.reloadable) os << " (reloadable)";
            os << "\n";
            if (k.secret && secrets == Secrets::Redact &&
                !static_cast<const std::string*>(k.field(const_cast<Config&>(cfg)))->empty())
                os << "# " << k.key << " is set (not printed)\n";
            else
                os << k.key << " = " << shownValue(k, cfg, secrets) << "\n";
        }
    }
    return os.str();
}

}  // namespace snomote::core
