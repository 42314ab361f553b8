#pragma once
// The few file-system calls the recorders make, behind an interface so tests can inject a full
// disk (low free space, ENOSPC on write) without a real tmpfs or loop device.

#include <sys/types.h>
#include <cstddef>
#include <cstdint>

namespace snomote::record {

class FileSystem {
  public:
    virtual ~FileSystem() = default;
    // open(2); returns the descriptor or -1 with errno set.
    virtual int open(const char* path, int flags, mode_t mode) = 0;
    // write(2) / pwrite(2) / fdatasync(2) / close(2): as the system calls, -1 with errno set.
    virtual ssize_t write(int fd, const void* data, size_t size) = 0;
    virtual ssize_t pwrite(int fd, const void* data, size_t size, off_t offset) = 0;
    virtual int datasync(int fd) = 0;
    virtual int close(int fd) = 0;
    // Bytes available to an unprivileged writer on the file system holding `path` (statvfs
    // f_bavail * f_frsize). Returns false when it cannot be determined.
    virtual bool freeBytes(const char* path, uint64_t& bytes) = 0;
};

// The real calls. Stateless; one shared instance.
class PosixFileSystem final : public FileSystem {
  public:
    int open(const char* path, int flags, mode_t mode) override;
    ssize_t write(int fd, const void* data, size_t size) override;
    ssize_t pwrite(int fd, const void* data, size_t size, off_t offset) override;
    int datasync(int fd) override;
    int close(int fd) override;
    bool freeBytes(const char* path, uint64_t& bytes) override;
    static PosixFileSystem& instance();
};

// Writes all of `size` bytes, retrying short writes and EINTR. Returns false on an error
// (errno set); `written` (if given) gets the bytes that did reach the file.
bool writeAll(FileSystem& fs, int fd, const void* data, size_t size, size_t* written = nullptr);
bool pwriteAll(FileSystem& fs, int fd, const void* data, size_t size, off_t offset);

// mkdir -p. Returns false (errno set) when a component cannot be created.
bool makeDirs(const char* path);

}  // namespace snomote::record
