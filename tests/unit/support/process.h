#pragma once
// Helpers of the end-to-end tests that run snomoted and snomote-sim as processes: a temporary
// directory, whole-file I/O, spawning with the output in a log file, waiting with a timeout,
// and patching one key of a TOML config.
#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace snomote::test {

class TempDir {
public:
    explicit TempDir(const char* prefix = "snomote-test") {
        std::string tmpl = std::string("/tmp/") + prefix + "-XXXXXX";
        std::vector<char> buf(tmpl.begin(), tmpl.end());
        buf.push_back('\0');
        path_ = ::mkdtemp(buf.data()) ? buf.data() : "";
    }
    ~TempDir() {
        if (!path_.empty() && !std::getenv("SNOMOTE_KEEP_TEST_DIRS"))
            std::system(("rm -rf '" + path_ + "'").c_str());
    }
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    const std::string& path() const { return path_; }
    std::string file(const std::string& name) const { return path_ + "/" + name; }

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
    std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
}

inline bool fileExists(const std::string& path) { return ::access(path.c_str(), F_OK) == 0; }

// Names in `dir` starting with `prefix` and ending with `suffix`, sorted.
inline std::vector<std::string> listFiles(const std::string& dir, const std::string& prefix,
                                          const std::string& suffix) {
    std::vector<std::string> out;
    if (DIR* d = ::opendir(dir.c_str())) {
        while (dirent* e = ::readdir(d)) {
            const std::string n = e->d_name;
            if (n.size() >= prefix.size() + suffix.size() && n.compare(0, prefix.size(), prefix) == 0 &&
                n.compare(n.size() - suffix.size(), suffix.size(), suffix) == 0)
                out.push_back(dir + "/" + n);
        }
        ::closedir(d);
    }
    std::sort(out.begin(), out.end());
    return out;
}

// Starts `binary args...` with stdout and stderr appended to `log`; -1 on failure.
inline pid_t spawnLogged(const std::string& binary, const std::vector<std::string>& args,
                         const std::string& log) {
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(binary.c_str()));
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    pid_t pid = -1;
    if (posix_spawn(&pid, binary.c_str(), &fa, nullptr, argv.data(), environ) != 0) pid = -1;
    posix_spawn_file_actions_destroy(&fa);
    return pid;
}

// Waits up to `timeout_s` for `pid` to exit: its exit code, 128+signal, or -1 on timeout (it
// is then killed).
inline int waitExit(pid_t pid, double timeout_s) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < until) {
        int status = 0;
        if (::waitpid(pid, &status, WNOHANG) == pid)
            return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    ::kill(pid, SIGKILL);
    ::waitpid(pid, nullptr, 0);
    return -1;
}

// Waits up to `timeout_s` for `path` to exist.
inline bool waitForFile(const std::string& path, double timeout_s) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < until) {
        if (fileExists(path)) return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
}

// Replaces the value of `key` in `[section]` of a TOML text (the line `key = ...`); appends
// it to the section when absent. Enough for the flat configs of snomote.
inline std::string patchToml(const std::string& text, const std::string& section,
                             const std::string& key, const std::string& value) {
    std::istringstream in(text);
    std::string line, out, current;
    bool done = false;
    auto flushAppend = [&] {
        if (current == section && !done) {
            out += key + " = " + value + "\n";
            done = true;
        }
    };
    while (std::getline(in, line)) {
        const size_t first = line.find_first_not_of(" \t");
        if (first != std::string::npos && line[first] == '[') {
            flushAppend();
            current = line.substr(first + 1, line.find(']') - first - 1);
        } else if (current == section && !done && first != std::string::npos &&
                   line.compare(first, key.size(), key) == 0) {
            const size_t eq = line.find_first_not_of(" \t", first + key.size());
            if (eq != std::string::npos && line[eq] == '=') {
                out += key + " = " + value + "\n";
                done = true;
                continue;
            }
        }
        out += line + "\n";
    }
    flushAppend();
    return out;
}

// Splits a CSV row at commas.
inline std::vector<std::string> splitCsv(const std::string& line) {
    std::vector<std::string> f;
    size_t start = 0;
    for (;;) {
        const size_t c = line.find(',', start);
        f.push_back(line.substr(start, c == std::string::npos ? std::string::npos : c - start));
        if (c == std::string::npos) return f;
        start = c + 1;
    }
}

// The fields joined back into a CSV row (for failure messages).
inline std::string joinCsv(const std::vector<std::string>& fields) {
    std::string line;
    for (const std::string& f : fields) line += (line.empty() ? "" : ",") + f;
    return line;
}

// The data rows of a CSV file (the header row skipped), each split at commas.
inline std::vector<std::vector<std::string>> csvRows(const std::string& path) {
    std::vector<std::vector<std::string>> rows;
    std::istringstream in(readFile(path));
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) rows.push_back(splitCsv(line));
    return rows;
}

// The data rows of every science log (science-*.csv) in dir, file after file.
inline std::vector<std::vector<std::string>> scienceRows(const std::string& dir) {
    std::vector<std::vector<std::string>> rows;
    for (const std::string& file : listFiles(dir, "science-", ".csv")) {
        std::vector<std::vector<std::string>> r = csvRows(file);
        rows.insert(rows.end(), std::make_move_iterator(r.begin()), std::make_move_iterator(r.end()));
    }
    return rows;
}

}  // namespace snomote::test
