// libFuzzer target: arbitrary text through core::parseConfig, which must never throw or crash,
// and must name the file in every error.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "snomote/core/config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    snomote::core::Config cfg;
    snomote::core::ConfigError error;
    try {
        if (!snomote::core::parseConfig(text, "fuzz.toml", cfg, error) &&
            error.message.rfind("fuzz.toml", 0) != 0)
            std::abort();
    } catch (...) {
        std::abort();  // parseConfig promises never to throw
    }
    return 0;
}
