#include "snomote/record/file_system.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>
#include <cerrno>
#include <cstring>

namespace snomote::record {

int PosixFileSystem::open(const char* path, int flags, mode_t mode) {
    int fd;
    do {
        fd = ::open(path, flags | O_CLOEXEC, mode);
    } while (fd < 0 && errno == EINTR);
    return fd;
}

ssize_t PosixFileSystem::write(int fd, const void* data, size_t size) {
    return ::write(fd, data, size);
}

ssize_t PosixFileSystem::pwrite(int fd, const void* data, size_t size, off_t offset) {
    return ::pwrite(fd, data, size, offset);
}

int PosixFileSystem::datasync(int fd) {
    return ::fdatasync(fd);
}

int PosixFileSystem::close(int fd) {
    return ::close(fd);
}

bool PosixFileSystem::freeBytes(const char* path, uint64_t& bytes) {
    struct statvfs st;
    if (::statvfs(path, &st) != 0) return false;
    bytes = static_cast<uint64_t>(st.f_bavail) * static_cast<uint64_t>(st.f_frsize);
    return true;
}

PosixFileSystem& PosixFileSystem::instance() {
    static PosixFileSystem fs;
    return fs;
}

bool writeAll(FileSystem& fs, int fd, const void* data, size_t size, size_t* written) {
    const char* p = static_cast<const char*>(data);
    size_t done = 0;
    bool ok = true;
    while (done < size) {
        ssize_t n = fs.write(fd, p + done, size - done);
        if (n < 0) {
            if (errno == EINTR) continue;
            ok = false;
            break;
        }
        if (n == 0) {  // a regular file never does this; treat it as a full disk
            errno = ENOSPC;
            ok = false;
            break;
        }
        done += static_cast<size_t>(n);
    }
    if (written) *written = done;
    return ok;
}

bool pwriteAll(FileSystem& fs, int fd, const void* data, size_t size, off_t offset) {
    const char* p = static_cast<const char*>(data);
    size_t done = 0;
    while (done < size) {
        ssize_t n = fs.pwrite(fd, p + done, size - done, offset + static_cast<off_t>(done));
        if (n < 0) {
            if (errno == EINTR) continue;
            return false;
        }
        if (n == 0) {
            errno = ENOSPC;
            return false;
        }
        done += static_cast<size_t>(n);
    }
    return true;
}

bool makeDirs(const char* path) {
    char buf[4096];
    size_t len = std::strlen(path);
    if (len == 0 || len >= sizeof buf) {
        errno = ENAMETOOLONG;
        return false;
    }
    std::memcpy(buf, path, len + 1);
    for (size_t i = 1; i <= len; ++i) {
        if (buf[i] != '/' && buf[i] != '\0') continue;
        char saved = buf[i];
        buf[i] = '\0';
        if (::mkdir(buf, 0755) != 0 && errno != EEXIST) return false;
        buf[i] = saved;
    }
    struct stat st;
    if (::stat(path, &st) != 0) return false;
    if (!S_ISDIR(st.st_mode)) {
        errno = ENOTDIR;
        return false;
    }
    return true;
}

}  // namespace snomote::record
