#pragma once
// The daemon's configuration: one schema, one TOML file (DESIGN.md "Config").
//
// Every key is declared once, in a module's `config_keys.def` (listed in
// snomote/core/config_keys.def), with its type, default, range, a reloadable flag and a one-line
// doc. From that list come the typed struct below (cfg.loop.rate_hz), the parser's checks, the
// output of `snomoted --print-config`, and the test that keeps config/*.toml complete.
//
// Declaring keys in a .def file:
//   SNOMOTE_CONFIG_SECTION(name, "doc")            starts section [name]
//   SNOMOTE_CONFIG_KEY(section, key, type, default, min, max, reloadable, "doc")
//                                                  type: Bool, Int, Double or String
//                                                  (min/max are ignored for Bool and String)
//   SNOMOTE_CONFIG_ENUM(section, key, "default", "a|b|c", reloadable, "doc")
//                                                  a String limited to the listed choices
//   SNOMOTE_CONFIG_SECRET(section, key, "doc")     a String that --print-config does not show
//                                                  (a password or token; not reloadable)
//   SNOMOTE_CONFIG_END(name)                        ends it
// Key names carry their unit (rate_hz, budget_us, max_roll_deg).

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace snomote::core {

enum class KeyType { Bool, Int, Double, String };

namespace config_detail {
using Bool = bool;
using Int = int64_t;
using Double = double;
using String = std::string;
}  // namespace config_detail

struct Config {
#define SNOMOTE_CONFIG_SECTION(sec, doc) struct sec##_section {
#define SNOMOTE_CONFIG_KEY(sec, key, type, def, lo, hi, reload, doc) config_detail::type key = def;
#define SNOMOTE_CONFIG_ENUM(sec, key, def, choices, reload, doc) std::string key = def;
#define SNOMOTE_CONFIG_SECRET(sec, key, doc) std::string key;
#define SNOMOTE_CONFIG_END(sec) \
    }                           \
    sec;
#include "snomote/core/config_keys.def"
#undef SNOMOTE_CONFIG_SECTION
#undef SNOMOTE_CONFIG_KEY
#undef SNOMOTE_CONFIG_ENUM
#undef SNOMOTE_CONFIG_SECRET
#undef SNOMOTE_CONFIG_END
    std::string source_path;   // the file it was loaded from ("" = built-in defaults)
    int64_t load_time_ns = 0;  // CLOCK_REALTIME when it was loaded
};

struct KeySpec {
    const char* section;
    const char* key;
    KeyType type;
    double min;  // Int and Double
    double max;
    bool reloadable;
    const char* doc;
    const char* choices;  // String: "a|b|c", or nullptr for free text
    void* (*field)(Config&);  // where the value lives in a Config
    bool secret = false;      // never printed (SNOMOTE_CONFIG_SECRET)
};

// The schema: every key in declaration order.
const std::vector<KeySpec>& configSchema();
const char* sectionDoc(std::string_view section);

struct ConfigError {
    std::string message;  // "FILE:LINE: key: what is wrong", ready to print
};

// Loads and checks `path`. Keys absent from the file keep their defaults. Any error (missing
// or unreadable file, syntax, unknown key, wrong type, out of range) returns false and fills
// `error`; `out` is then unspecified. Never throws.
bool loadConfig(const std::string& path, Config& out, ConfigError& error);
// Same, from text in memory (`name` is used in messages).
bool parseConfig(std::string_view text, const std::string& name, Config& out, ConfigError& error);

// Copies the reloadable keys of `fresh` into `live`. Returns the names ("section.key") of
// non-reloadable keys whose values differ (they keep their old value until a restart).
std::vector<std::string> applyReload(const Config& fresh, Config& live);

// One schema key's value copied from `from` to `to` (the key's own type).
void copyConfigKey(const KeySpec& k, const Config& from, Config& to);

// Whether formatConfig writes secrets: `snomoted --print-config` output ends up in terminals,
// notes and bug reports, so by default a set secret is only mentioned and the password of a
// URL (http://user:password@host) is masked; a tool writing a config to run from includes them.
enum class Secrets { Redact, Include };

// The effective configuration as a commented TOML document.
std::string formatConfig(const Config& cfg, Secrets secrets = Secrets::Redact);

}  // namespace snomote::core
