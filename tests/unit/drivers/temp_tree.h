#pragma once
// A temporary directory laid out like /sys/class/pwm or an IIO device, for driver tests.

#include <fcntl.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace snomote::test {

class TempTree {
  public:
    TempTree() {
        char templ[] = "/tmp/snomote-test-XXXXXX";
        const char* p = ::mkdtemp(templ);
        root_ = p ? p : "";
    }
    ~TempTree() {
        std::error_code ec;
        std::filesystem::remove_all(root_, ec);
    }
    TempTree(const TempTree&) = delete;
    TempTree& operator=(const TempTree&) = delete;

    const std::string& root() const { return root_; }
    std::string path(const std::string& rel) const { return root_ + "/" + rel; }

    void write(const std::string& rel, const std::string& text) const {
        const std::filesystem::path p = path(rel);
        std::filesystem::create_directories(p.parent_path());
        std::ofstream(p, std::ios::trunc) << text;
    }
    std::string read(const std::string& rel) const {
        std::ifstream in(path(rel));
        std::stringstream ss;
        ss << in.rdbuf();
        return ss.str();
    }
    bool exists(const std::string& rel) const { return std::filesystem::exists(path(rel)); }

    // pwmchipN with an empty export file; with `exported`, also pwmM/ as the kernel makes it.
    void makePwmChip(int chip) const { write("pwmchip" + std::to_string(chip) + "/export", ""); }
    void makePwmChannel(int chip, int channel, const std::string& period = "0\n",
                        const std::string& duty = "0\n", const std::string& enable = "0\n",
                        bool polarity = true) const {
        const std::string d =
            "pwmchip" + std::to_string(chip) + "/pwm" + std::to_string(channel) + "/";
        write(d + "period", period);
        write(d + "duty_cycle", duty);
        write(d + "enable", enable);
        if (polarity) write(d + "polarity", "normal\n");
    }

  private:
    std::string root_;
};

}  // namespace snomote::test
