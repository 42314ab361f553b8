#pragma once
// Helpers shared by the record tests: temporary directories, file reading, and a FileSystem
// that can fake a full disk.

#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "snomote/record/file_system.h"

namespace snomote::record::test {

// A fresh directory under $TMPDIR, removed when the object goes out of scope.
class TempDir {
  public:
    TempDir() {
        std::string tmpl =
            (std::filesystem::temp_directory_path() / "snomote-record-XXXXXX").string();
        path_ = ::mkdtemp(tmpl.data()) ? tmpl : "";
    }
    ~TempDir() {
        std::error_code ec;
        if (!path_.empty()) std::filesystem::remove_all(path_, ec);
    }
    const std::string& path() const { return path_; }
    std::string operator/(const std::string& name) const { return path_ + "/" + name; }

  private:
    std::string path_;
};

inline std::string readFile(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

inline void writeFile(const std::string& path, const std::string& text) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out << text;
}

inline std::vector<std::string> splitLines(const std::string& text) {
    std::vector<std::string> lines;
    std::string cur;
    for (char c : text) {
        if (c == '\n') {
            lines.push_back(cur);
            cur.clear();
        } else {
            cur += c;
        }
    }
    if (!cur.empty()) lines.push_back(cur);
    return lines;
}

inline std::vector<std::string> splitFields(const std::string& line, char sep = ',') {
    std::vector<std::string> f(1);
    for (char c : line) {
        if (c == sep)
            f.emplace_back();
        else
            f.back() += c;
    }
    return f;
}

// Files in `dir` whose names start with `prefix` and end with `suffix`, sorted.
inline std::vector<std::string> listFiles(const std::string& dir, const std::string& prefix,
                                          const std::string& suffix) {
    std::set<std::string> names;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
        std::string n = e.path().filename().string();
        if (n.rfind(prefix, 0) == 0 && n.size() >= suffix.size() &&
            n.compare(n.size() - suffix.size(), suffix.size(), suffix) == 0)
            names.insert(n);
    }
    return {names.begin(), names.end()};
}

// The real file system, with knobs: a reported amount of free space, writes failing with
// ENOSPC for files whose path contains a marker, and short writes of at most N bytes (what a
// signal or a full disk does to write(2)).
class FakeFileSystem : public FileSystem {
  public:
    uint64_t free_bytes = 1ull << 40;
    bool free_bytes_fails = false;
    std::string fail_writes_containing;  // empty = none
    size_t max_write_bytes = 0;          // 0 = no limit
    uint64_t failed_writes = 0;

    int open(const char* path, int flags, mode_t mode) override {
        int fd = real().open(path, flags, mode);
        if (fd >= 0) {
            if (fd >= static_cast<int>(paths_.size())) paths_.resize(static_cast<size_t>(fd) + 1);
            paths_[static_cast<size_t>(fd)] = path;
        }
        return fd;
    }
    ssize_t write(int fd, const void* data, size_t size) override {
        if (failing(fd)) {
            ++failed_writes;
            errno = ENOSPC;
            return -1;
        }
        if (max_write_bytes > 0 && size > max_write_bytes) size = max_write_bytes;
        return real().write(fd, data, size);
    }
    ssize_t pwrite(int fd, const void* data, size_t size, off_t offset) override {
        if (failing(fd)) {
            ++failed_writes;
            errno = ENOSPC;
            return -1;
        }
        if (max_write_bytes > 0 && size > max_write_bytes) size = max_write_bytes;
        return real().pwrite(fd, data, size, offset);
    }
    int datasync(int fd) override { return real().datasync(fd); }
    int close(int fd) override { return real().close(fd); }
    bool freeBytes(const char*, uint64_t& bytes) override {
        if (free_bytes_fails) return false;
        bytes = free_bytes;
        return true;
    }

  private:
    static PosixFileSystem& real() { return PosixFileSystem::instance(); }
    bool failing(int fd) const {
        return !fail_writes_containing.empty() && fd >= 0 &&
               static_cast<size_t>(fd) < paths_.size() &&
               paths_[static_cast<size_t>(fd)].find(fail_writes_containing) != std::string::npos;
    }
    std::vector<std::string> paths_;
};

}  // namespace snomote::record::test
