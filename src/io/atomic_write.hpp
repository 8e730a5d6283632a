#pragma once
// Internal to ddscara::io: writes a file through a temporary name beside it and a rename, so a reader
// never sees a half-written file and a failed write leaves the old file as it was. `fail(path, what)`
// reports an error in the caller's exception type (RobotFileError, ConfigFileError) and must not return.

#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>
#include <unistd.h>

namespace ddscara::io::detail {

template <typename Fail>
void write_atomically(const std::string& path, const std::string& text, Fail&& fail) {
  const std::filesystem::path target(path);
  std::filesystem::path tmp = target;
  tmp += ".tmp." + std::to_string(static_cast<long>(::getpid()));
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) fail(path, "cannot open temporary file " + tmp.string() + " for writing");
    out << text;
    out.flush();
    if (!out) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      fail(path, "write failed");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, target, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    fail(path, "cannot rename temporary file into place: " + ec.message());
  }
}

}  // namespace ddscara::io::detail
